"""A pushbroom (ADS) block given in UTM adjusts to the same ground as the same block given locally."""

import shutil

import numpy as np
import pytest
from helpers.csv_rows import read_rows as _read
from helpers.csv_rows import write_rows as _write

from pushbroom.cli import main
from pushbroom.geodesy.attitude import map_opk_from_enu_opk, map_from_frame_rotation
from pushbroom.geodesy.crs import ComputationFrame
from pushbroom.linescan.block import LinescanBlock
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

# The local frame is ENU at this point: 2.5 deg east of the central meridian of UTM 32N, where the
# meridian convergence is about 1.8 deg, so a map attitude differs visibly from an ENU attitude.
ORIGIN = (11.5, 46.0, 0.0)
UTM = "EPSG:32632"


def _columns(path, names):
    header, rows = _read(path)
    return np.array([[float(r[header.index(c)]) for c in names] for r in rows]), rows, header


@pytest.fixture(scope="module")
def simulated():
    return simulate_ads_block(AdsBlockSpec(strips=2, length_m=600.0, tie_spacing_m=150.0, check_points=4, seed=3))


@pytest.fixture(scope="module")
def local_project(simulated, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ads_crs") / "local"
    write_linescan_project(simulated.block, folder)
    assert main(["adjust", str(folder), "--quiet"]) == 0
    return folder


def _utm_copy(local, target):
    """The local project expressed in UTM 32N: positions, map attitudes per sample, ground points."""
    shutil.copytree(local, target, ignore=shutil.ignore_patterns("out"))
    frame = ComputationFrame.enu_at(UTM, *ORIGIN)
    toml = (target / "project.toml").read_text().replace('crs = "local"', f'crs = "{UTM}"')
    (target / "project.toml").write_text(toml)
    xyz, rows, header = _columns(target / "trajectory.csv", "xyz")
    opk = np.radians(_columns(target / "trajectory.csv", ("omega", "phi", "kappa"))[0])
    user = frame.from_frame(xyz)
    opk_map = np.degrees(map_opk_from_enu_opk(frame, user, opk))
    for r, p, a in zip(rows, user, opk_map):
        for c, v in zip("xyz", p):
            r[header.index(c)] = "%.6f" % v
        for c, v in zip(("omega", "phi", "kappa"), a):
            r[header.index(c)] = "%.10f" % v
    _write(target / "trajectory.csv", header, rows)
    xyz, rows, header = _columns(target / "ground_points.csv", "xyz")
    for r, p in zip(rows, frame.from_frame(xyz)):
        for c, v in zip("xyz", p):
            r[header.index(c)] = "%.6f" % v
    _write(target / "ground_points.csv", header, rows)
    if (target / "images.csv").exists():
        xyz, rows, header = _columns(target / "images.csv", "xyz")
        opk = np.radians(_columns(target / "images.csv", ("omega", "phi", "kappa"))[0])
        user = frame.from_frame(xyz)
        opk_map = np.degrees(map_opk_from_enu_opk(frame, user, opk))
        for r, p, a in zip(rows, user, opk_map):
            for c, v in zip("xyz", p):
                r[header.index(c)] = "%.6f" % v
            for c, v in zip(("omega", "phi", "kappa"), a):
                r[header.index(c)] = "%.10f" % v
        _write(target / "images.csv", header, rows)
    return frame


def test_utm_block_is_read_into_an_enu_frame_with_rigorous_attitudes(local_project, tmp_path):
    frame = _utm_copy(local_project, tmp_path / "utm")
    local = read_project(local_project)
    utm = read_project(tmp_path / "utm")
    assert isinstance(utm, LinescanBlock) and utm.computation_frame.kind == "enu"
    # The computation frame differs from the local one by a rigid motion: the same samples, moved.
    moved = utm.computation_frame
    for a, b in zip(local.strips, utm.strips):
        ecef = frame.ecef_from_frame(a.positions_m)
        np.testing.assert_allclose(moved.frame_from_ecef_points(ecef), b.positions_m, atol=2e-6)
        # Attitudes: M_utm_frame = M_local . (rotation local -> utm frame), per sample.
        rotation = frame.frame_from_ecef @ moved.frame_from_ecef.T   # utm-frame vectors -> local frame
        expected = a.sample_rotations() @ rotation
        np.testing.assert_allclose(b.sample_rotations(), expected, atol=2e-9)
    # The map attitudes in the file differ from the ENU ones by the convergence (about 1.8 deg in kappa).
    opk_map = np.radians(_columns(tmp_path / "utm" / "trajectory.csv", ("omega", "phi", "kappa"))[0])
    dkappa = np.degrees(np.angle(np.exp(1j * (opk_map[:, 2] - local.strips[0].opk_rad[0, 2]))))
    assert 1.5 < np.abs(dkappa[0]) < 2.1
    # ... and the change of basis varies along the strip (per-sample conversion).
    position = _columns(tmp_path / "utm" / "trajectory.csv", "xyz")[0]
    r = map_from_frame_rotation(moved, position[[0, -1]])
    assert np.abs(r[0] - r[1]).max() > 1e-5


def test_utm_block_adjusts_to_the_same_ground(local_project, tmp_path):
    frame = _utm_copy(local_project, tmp_path / "utm")
    assert main(["adjust", str(tmp_path / "utm"), "--quiet"]) == 0
    ids_local = _read(local_project / "out" / "points.csv")[1]
    ids_utm = _read(tmp_path / "utm" / "out" / "points.csv")[1]
    assert [r[0] for r in ids_local] == [r[0] for r in ids_utm]
    local_xyz = _columns(local_project / "out" / "points.csv", "xyz")[0]
    utm_xyz = _columns(tmp_path / "utm" / "out" / "points.csv", "xyz")[0]
    difference = frame.to_frame(utm_xyz) - local_xyz
    print(f"ADS block in UTM vs local: max ground difference {np.abs(difference).max() * 1000:.3f} mm")
    assert np.abs(difference).max() < 1e-3

    # Adjusted trajectories, written in UTM with map attitudes, are the local ones moved.
    local_eo, _, _ = _columns(local_project / "out" / "trajectory.csv", ("x", "y", "z", "omega", "phi", "kappa"))
    utm_eo, _, _ = _columns(tmp_path / "utm" / "out" / "trajectory.csv", ("x", "y", "z", "omega", "phi", "kappa"))
    position_difference = frame.to_frame(utm_eo[:, :3]) - local_eo[:, :3]
    print(f"trajectory: max position difference {np.abs(position_difference).max() * 1000:.3f} mm")
    assert np.abs(position_difference).max() < 1e-3
    expected = np.degrees(map_opk_from_enu_opk(frame, utm_eo[:, :3], np.radians(local_eo[:, 3:])))
    angle_difference = np.angle(np.exp(1j * np.radians(utm_eo[:, 3:] - expected)))
    print(f"trajectory: max attitude difference {np.abs(angle_difference).max():.2e} rad")
    assert np.abs(angle_difference).max() < 2e-7


def test_pushbroom_block_refuses_the_as_if_cartesian_map(local_project, tmp_path):
    _utm_copy(local_project, tmp_path / "utm")
    path = tmp_path / "utm" / "project.toml"
    path.write_text(path.read_text().replace("[adjustment]", '[adjustment]\nobject_space = "map_projection"'))
    from frame.errors import ProjectFormatError
    with pytest.raises(ProjectFormatError) as info:
        read_project(tmp_path / "utm")
    assert info.value.column == "adjustment.object_space" and "pushbroom" in str(info.value)


def test_mixed_block_with_frame_images_in_utm(simulated, local_project, tmp_path):
    """Frame images beside the strips share the ENU frame; their EO comes back in UTM."""
    from frame.collinearity import project_to_focal_plane
    from frame.rotation import rotation_matrix

    local = tmp_path / "local"
    shutil.copytree(local_project, local, ignore=shutil.ignore_patterns("out"))
    f, pixel, width, height = 100.0, 0.012, 4000, 6000
    (local / "project.toml").write_text((local / "project.toml").read_text() + f"""
[[cameras]]
id = "dmc"
type = "frame"
focal_length = {f}
pixel_size = {pixel}
width = {width}
height = {height}
""")
    positions = np.array([[200.0, 0.0, 1300.0], [400.0, 0.0, 1300.0]])
    opk = np.radians([[0.2, -0.1, 0.0], [-0.1, 0.3, 0.5]])
    rows = [["image", "camera", "x", "y", "z", "omega", "phi", "kappa"]]
    for k in range(2):
        rows.append([f"frame{k}", "dmc", *("%.6f" % v for v in positions[k] + 1.0),
                     *("%.8f" % v for v in np.degrees(opk[k]) + 0.05)])
    _write(local / "images.csv", rows[0], rows[1:])
    ids = np.array(list(simulated.true_points))
    xyz = np.array([simulated.true_points[q] for q in ids])
    rng = np.random.default_rng(8)
    extra = []
    for k in range(2):
        proj = project_to_focal_plane(xyz, positions[k], rotation_matrix(*opk[k]), f)
        col = proj.xy_mm[:, 0] / pixel + (width - 1) / 2 + rng.normal(0, 0.3, len(xyz))
        row = (height - 1) / 2 - proj.xy_mm[:, 1] / pixel + rng.normal(0, 0.3, len(xyz))
        inside = (col > 0) & (col < width - 1) & (row > 0) & (row < height - 1)
        extra += [f"{q},frame{k},{c:.4f},{r:.4f},\n" for q, c, r in zip(ids[inside], col[inside], row[inside])]
    with open(local / "image_points.csv", "a") as fh:
        fh.write("".join(extra))
    assert main(["adjust", str(local), "--quiet"]) == 0
    frame = _utm_copy(local, tmp_path / "utm")
    block = read_project(tmp_path / "utm")
    assert block.frame.computation_frame is block.computation_frame
    assert main(["adjust", str(tmp_path / "utm"), "--quiet"]) == 0
    difference = (frame.to_frame(_columns(tmp_path / "utm" / "out" / "points.csv", "xyz")[0])
                  - _columns(local / "out" / "points.csv", "xyz")[0])
    local_eo = _columns(local / "out" / "images.csv", ("x", "y", "z", "omega", "phi", "kappa"))[0]
    utm_eo = _columns(tmp_path / "utm" / "out" / "images.csv", ("x", "y", "z", "omega", "phi", "kappa"))[0]
    position_difference = frame.to_frame(utm_eo[:, :3]) - local_eo[:, :3]
    expected = np.degrees(map_opk_from_enu_opk(frame, utm_eo[:, :3], np.radians(local_eo[:, 3:])))
    print(f"mixed block in UTM: ground {np.abs(difference).max() * 1000:.3f} mm, frame EO "
          f"{np.abs(position_difference).max() * 1000:.3f} mm")
    assert np.abs(difference).max() < 1e-3 and np.abs(position_difference).max() < 1e-3
    np.testing.assert_allclose(utm_eo[:, 3:], expected, atol=1e-6)
