"""roll, pitch, heading in images.csv and trajectory.csv, with the [navigation] mounting.

The reference is built independently of the library: scipy's Rotation for the navigation and
boresight rotations, and pyproj's meridian convergence for the map's grid axes (grid north is
true north turned by the convergence gamma about the vertical, east of the central meridian
towards the east: map_from_enu = R_z(gamma)).
"""

import shutil

import numpy as np
import pyproj
import pytest
from helpers.csv_rows import float_columns as _column
from helpers.csv_rows import read_rows as _read
from helpers.csv_rows import write_rows as _write
from scipy.spatial.transform import Rotation

from frame.bundle import adjust_block
from frame.errors import ProjectFormatError
from frame.rotation import rotation_matrix
from pushbroom.geodesy.attitude import map_opk_from_enu_opk
from pushbroom.geodesy.crs import ComputationFrame
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

UTM = "EPSG:32632"
ORIGIN = (10.8, 46.3, 0.0)     # 1.8 deg east of the central meridian: convergence about 1.3 deg
ENU_FROM_NED = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
BORESIGHT_DEG = np.array([0.3, -0.2, 0.5])
# A camera mounted turned by 90 deg: image x to the right wing (body y), image y forward.
BODY_FROM_CAMERA = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
NAV_TOML = ("\n[navigation]\nboresight = [0.3, -0.2, 0.5]\n"
            "body_from_camera = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]\n")


def _map_from_enu(positions_utm):
    """R_z(gamma) with pyproj's meridian convergence at each position (n, 3, 3)."""
    lon, lat = pyproj.Transformer.from_crs(UTM, "EPSG:4326", always_xy=True).transform(
        positions_utm[:, 0], positions_utm[:, 1])
    gamma = np.radians(pyproj.Proj(UTM).get_factors(lon, lat).meridian_convergence)
    return Rotation.from_euler("z", np.asarray(gamma)[:, None]).as_matrix()


def _mount():
    return Rotation.from_euler("XYZ", np.radians(BORESIGHT_DEG)).as_matrix() @ BODY_FROM_CAMERA


def _map_rotation_from_navigation(rph_deg, map_from_enu):
    """M_map = (map_from_enu . enu_from_ned . ned_from_body . body_from_mount . body_from_camera)^T."""
    ned_from_body = Rotation.from_euler("ZYX", np.radians(rph_deg[:, ::-1])).as_matrix()
    return np.swapaxes(map_from_enu @ ENU_FROM_NED @ ned_from_body @ _mount(), 1, 2)


def _navigation_from_map_opk(opk_map_rad, map_from_enu):
    """The inverse, by scipy: roll, pitch, heading (deg) of map attitudes."""
    m = rotation_matrix(*opk_map_rad.T)
    ned_from_body = ENU_FROM_NED.T @ np.swapaxes(map_from_enu, 1, 2) @ np.swapaxes(m, 1, 2) @ _mount().T
    heading, pitch, roll = np.degrees(Rotation.from_matrix(ned_from_body).as_euler("ZYX")).T
    return np.column_stack([roll, pitch, heading])


@pytest.fixture(scope="module")
def frame_project(tmp_path_factory):
    """A simulated frame block in UTM, omega-phi-kappa form, adjusted."""
    folder = tmp_path_factory.mktemp("nav") / "opk"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5,
                                        check_points=4, seed=11), folder)
    frame = ComputationFrame.enu_at(UTM, *ORIGIN)
    (folder / "project.toml").write_text((folder / "project.toml").read_text().replace('crs = "local"',
                                                                                     f'crs = "{UTM}"'))
    for name, angles in (("images.csv", True), ("ground_points.csv", False)):
        header, rows = _read(folder / name)
        user = frame.from_frame(_column(header, rows, "xyz"))
        opk = (np.degrees(map_opk_from_enu_opk(frame, user,
                                               np.radians(_column(header, rows, ("omega", "phi", "kappa")))))
               if angles else None)
        for i, r in enumerate(rows):
            for c, v in zip("xyz", user[i]):
                r[header.index(c)] = "%.6f" % v
            if angles:
                for c, v in zip(("omega", "phi", "kappa"), opk[i]):
                    r[header.index(c)] = "%.10f" % v
        _write(folder / name, header, rows)
    return folder


def _navigation_copy(source, target):
    """images.csv with roll, pitch, heading (and their sigmas) instead of omega, phi, kappa."""
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("out"))
    (target / "project.toml").write_text((target / "project.toml").read_text() + NAV_TOML)
    header, rows = _read(target / "images.csv")
    position = _column(header, rows, "xyz")
    opk = np.radians(_column(header, rows, ("omega", "phi", "kappa")))
    rph = _navigation_from_map_opk(opk, _map_from_enu(position))
    for old, new in zip(("omega", "phi", "kappa"), ("roll", "pitch", "heading")):
        header[header.index(old)] = new
        header[header.index(f"sigma_{old}")] = f"sigma_{new}"
    for r, a in zip(rows, rph):
        for c, v in zip(("roll", "pitch", "heading"), a):
            r[header.index(c)] = "%.10f" % v
    _write(target / "images.csv", header, rows)
    return rph


def test_navigation_angles_become_the_scipy_map_attitude(frame_project, tmp_path):
    rng = np.random.default_rng(8)
    folder = tmp_path / "nav"
    shutil.copytree(frame_project, folder)
    toml = (folder / "project.toml").read_text() + NAV_TOML
    # object_space = "map_projection" keeps the map attitudes, so they can be compared as read.
    (folder / "project.toml").write_text(toml.replace("[adjustment]", '[adjustment]\nobject_space = "map_projection"'))
    header, rows = _read(folder / "images.csv")
    position = _column(header, rows, "xyz")
    rph = np.column_stack([rng.uniform(-5, 5, len(rows)), rng.uniform(-5, 5, len(rows)), rng.uniform(-180, 180, len(rows))])
    for old, new in zip(("omega", "phi", "kappa"), ("roll", "pitch", "heading")):
        header[header.index(old)] = new
        header[header.index(f"sigma_{old}")] = f"sigma_{new}"
    for r, a in zip(rows, rph):
        for c, v in zip(("roll", "pitch", "heading"), a):
            r[header.index(c)] = "%.10f" % v
    _write(folder / "images.csv", header, rows)
    block = read_project(folder)
    expected = _map_rotation_from_navigation(rph, _map_from_enu(position))
    got = rotation_matrix(*block.images.opk_rad.T)
    # 3e-8 rad (0.006"): PROJ computes its convergence by numerical differentiation.
    np.testing.assert_allclose(got, expected, atol=3e-8)
    # Without the convergence the attitude would be off by about 1.3 deg in kappa.
    wrong = _map_rotation_from_navigation(rph, np.eye(3)[None])
    assert np.abs(got - wrong).max() > 0.02


def test_isotropic_navigation_sigmas_propagate_to_omega_phi_kappa(frame_project, tmp_path):
    """Propagated sigmas against a Monte Carlo of the scipy construction (3 % of 20,000 draws)."""
    rph = _navigation_copy(frame_project, tmp_path / "nav")
    header, rows = _read(tmp_path / "nav" / "images.csv")
    for r in rows:
        r[header.index("sigma_roll")], r[header.index("sigma_pitch")], r[header.index("sigma_heading")] = \
            "0.005", "0.005", "0.02"
    _write(tmp_path / "nav" / "images.csv", header, rows)
    block = read_project(tmp_path / "nav")
    position = _column(header, rows, "xyz")
    rng = np.random.default_rng(3)
    k = 0
    draws = rph[k] + rng.normal(size=(20000, 3)) * np.array([0.005, 0.005, 0.02])
    m = _map_rotation_from_navigation(draws, _map_from_enu(position[[k]]))
    omega, phi, kappa = (np.arctan2(-m[:, 2, 1], m[:, 2, 2]), np.arcsin(m[:, 2, 0]),
                         np.arctan2(-m[:, 1, 0], m[:, 0, 0]))
    spread = np.degrees([np.std(np.unwrap(a)) for a in (omega, phi, kappa)])
    got = np.degrees(block.images.opk_sigma_rad[k])
    print(f"propagated opk sigmas {got} deg, Monte Carlo {spread} deg")
    np.testing.assert_allclose(got, spread, rtol=0.03)


def test_navigation_block_adjusts_like_the_omega_phi_kappa_block(frame_project, tmp_path):
    _navigation_copy(frame_project, tmp_path / "nav")
    reference = read_project(frame_project)
    block = read_project(tmp_path / "nav")
    np.testing.assert_allclose(rotation_matrix(*block.images.opk_rad.T), rotation_matrix(*reference.images.opk_rad.T),
                               atol=3e-8)
    a, b = adjust_block(reference), adjust_block(block)
    difference = np.abs(a.points_xyz - b.points_xyz).max()
    print(f"navigation vs omega-phi-kappa input: max ground difference {difference * 1000:.4f} mm")
    assert difference < 1e-4


def test_trajectory_with_navigation_angles(tmp_path):
    sim = simulate_ads_block(AdsBlockSpec(strips=2, length_m=600.0, tie_spacing_m=150.0, check_points=4, seed=3))
    write_linescan_project(sim.block, tmp_path / "opk")
    frame = ComputationFrame.enu_at(UTM, *ORIGIN)
    folder = tmp_path / "opk"
    (folder / "project.toml").write_text((folder / "project.toml").read_text().replace('crs = "local"', f'crs = "{UTM}"'))
    for name in ("trajectory.csv", "ground_points.csv"):
        header, rows = _read(folder / name)
        user = frame.from_frame(_column(header, rows, "xyz"))
        if name == "trajectory.csv":
            opk = np.degrees(map_opk_from_enu_opk(frame, user,
                                                  np.radians(_column(header, rows, ("omega", "phi", "kappa")))))
        for i, r in enumerate(rows):
            for c, v in zip("xyz", user[i]):
                r[header.index(c)] = "%.6f" % v
            if name == "trajectory.csv":
                for c, v in zip(("omega", "phi", "kappa"), opk[i]):
                    r[header.index(c)] = "%.10f" % v
        _write(folder / name, header, rows)
    nav = tmp_path / "nav"
    shutil.copytree(folder, nav)
    (nav / "project.toml").write_text((nav / "project.toml").read_text() + NAV_TOML)
    header, rows = _read(nav / "trajectory.csv")
    position = _column(header, rows, "xyz")
    rph = _navigation_from_map_opk(np.radians(_column(header, rows, ("omega", "phi", "kappa"))), _map_from_enu(position))
    for old, new in zip(("omega", "phi", "kappa"), ("roll", "pitch", "heading")):
        header[header.index(old)] = new
        header[header.index(f"sigma_{old}")] = f"sigma_{new}"
    for r, a in zip(rows, rph):
        for c, v in zip(("roll", "pitch", "heading"), a):
            r[header.index(c)] = "%.10f" % v
    _write(nav / "trajectory.csv", header, rows)
    reference, block = read_project(folder), read_project(nav)
    for a, b in zip(reference.strips, block.strips):
        np.testing.assert_allclose(b.sample_rotations(), a.sample_rotations(), atol=3e-8)


def test_navigation_input_errors(frame_project, tmp_path):
    _navigation_copy(frame_project, tmp_path / "both")
    path = tmp_path / "both" / "images.csv"
    header, rows = _read(path)
    _write(path, header + ["omega"], [r + ["0"] for r in rows])
    with pytest.raises(ProjectFormatError, match="found both") as info:
        read_project(tmp_path / "both")
    assert info.value.line == 1
    _navigation_copy(frame_project, tmp_path / "mixed")
    path = tmp_path / "mixed" / "images.csv"
    header, rows = _read(path)
    rows[2][header.index("sigma_heading")] = ""
    _write(path, header, rows)
    with pytest.raises(ProjectFormatError, match="one kind per row") as info:
        read_project(tmp_path / "mixed")
    assert info.value.line == 4 and info.value.column == "sigma_roll"
    _navigation_copy(frame_project, tmp_path / "axes")
    toml = tmp_path / "axes" / "project.toml"
    toml.write_text(toml.read_text().replace("[0, 0, -1]]", "[0, 0, 1]]"))
    with pytest.raises(ProjectFormatError, match="determinant") as info:
        read_project(tmp_path / "axes")
    assert info.value.column == "navigation.body_from_camera"
