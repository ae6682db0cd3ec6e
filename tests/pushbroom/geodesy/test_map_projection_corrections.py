"""object_space = "map_projection": a true 3D block in UTM, adjusted as if Cartesian, needs the corrections.

The block is simulated in true 3D (the local frame is the ENU tangent frame at ORIGIN, straight
rays) with atmospheric refraction added to the image points (each ray bent by the standard
atmosphere for its own camera and ground heights), then written in UTM 32N with ellipsoidal
heights.  Computed as if easting, northing and height were Cartesian, the ground of a 10 km block
sags by D^2 / (2 R) (up to 3 m) and the rays are bent: the earth-curvature and refraction
corrections must bring the check points back.
"""

import shutil

import numpy as np
import pytest
from helpers.csv_rows import float_columns as _column
from helpers.csv_rows import read_rows as _read
from helpers.csv_rows import write_rows as _write

from frame.bundle import adjust_block, build_bundle
from frame.errors import ProjectFormatError
from frame.systematic_errors import refraction_correction
from pushbroom.geodesy.attitude import map_opk_from_enu_opk
from pushbroom.geodesy.crs import ComputationFrame
from pushbroom.project import read_project
from pushbroom.project.outputs import result_files
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

ORIGIN = (9.3, 46.0, 0.0)   # near the central meridian of UTM 32N: scale factor 0.9996 everywhere
UTM = "EPSG:32632"
SPEC = FrameBlockSpec(strips=3, images_per_strip=8, flying_height_m=3000.0, points_per_image=60, sigma_px=0.1,
                      control_points=6, check_points=12, gnss_imu=False, seed=5)


@pytest.fixture(scope="module")
def utm_project(tmp_path_factory):
    local = tmp_path_factory.mktemp("curvature") / "local"
    simulate_frame_block(SPEC, local)
    target = local.parent / "utm"
    shutil.copytree(local, target)
    # Refraction: the measured point lies outwards of the straight-ray projection, by the
    # standard-atmosphere displacement for the camera's and the point's own height.
    truth_h, truth_rows = _read(local / "truth" / "points.csv")
    point_z = {r[0]: float(r[truth_h.index("z")]) for r in truth_rows}
    img_h, img_rows = _read(local / "truth" / "images.csv")
    camera_z = {r[0]: float(r[img_h.index("z")]) for r in img_rows}
    header, rows = _read(target / "image_points.csv")
    col_row = _column(header, rows, ("col", "row"))
    w, h, px, f = SPEC.width, SPEC.height, SPEC.pixel_size_mm, SPEC.focal_length_mm
    xy = np.column_stack([(col_row[:, 0] - (w - 1) / 2) * px, ((h - 1) / 2 - col_row[:, 1]) * px])
    zc = np.array([camera_z[r[header.index("image")]] for r in rows])
    zg = np.array([point_z[r[header.index("point")]] for r in rows])
    bent = xy - refraction_correction(xy, [0.0, 0.0], f, zc, zg)
    for r, (x, y) in zip(rows, bent):
        r[header.index("col")] = "%.4f" % (x / px + (w - 1) / 2)
        r[header.index("row")] = "%.4f" % ((h - 1) / 2 - y / px)
    _write(target / "image_points.csv", header, rows)
    # The same block in UTM with ellipsoidal heights: positions, map attitudes, ground points.
    frame = ComputationFrame.enu_at(UTM, *ORIGIN)
    header, rows = _read(target / "images.csv")
    xyz = _column(header, rows, "xyz")
    user = frame.from_frame(xyz)
    opk = np.degrees(map_opk_from_enu_opk(frame, user, np.radians(_column(header, rows, ("omega", "phi", "kappa")))))
    for r, p, a in zip(rows, user, opk):
        for c, v in zip("xyz", p):
            r[header.index(c)] = "%.6f" % v
        for c, v in zip(("omega", "phi", "kappa"), a):
            r[header.index(c)] = "%.10f" % v
    _write(target / "images.csv", header, rows)
    header, rows = _read(target / "ground_points.csv")
    for r, p in zip(rows, frame.from_frame(_column(header, rows, "xyz"))):
        for c, v in zip("xyz", p):
            r[header.index(c)] = "%.6f" % v
    _write(target / "ground_points.csv", header, rows)
    return target


def _variant(source, target, object_space, corrections):
    shutil.copytree(source, target)
    toml = (target / "project.toml").read_text().replace('crs = "local"', f'crs = "{UTM}"')
    if object_space is not None:
        toml = toml.replace("[adjustment]", f'[adjustment]\nobject_space = "{object_space}"')
    if corrections:
        toml = toml.replace('self_calibration = "none"', 'self_calibration = "none"\nearth_curvature = true\n'
                            'refraction = true')
    assert 'self_calibration = "none"' in toml and "[adjustment]" in toml
    (target / "project.toml").write_text(toml)
    return read_project(target)


def _check_rmse(result):
    return np.array([result.check["rmse"][a] for a in "xyz"])


def test_corrections_make_the_as_if_cartesian_computation_right(utm_project, tmp_path):
    corrected = _variant(utm_project, tmp_path / "corrected", "map_projection", True)
    plain = _variant(utm_project, tmp_path / "plain", "map_projection", False)
    assert corrected.object_space == "map_projection" and corrected.computation_frame is None
    # The block keeps the map coordinates.
    header, rows = _read(utm_project / "ground_points.csv")
    np.testing.assert_array_equal(corrected.ground_points.xyz, _column(header, rows, "xyz"))
    with_corrections = adjust_block(corrected)
    assert with_corrections.bundle.known_corrections == {"dmc": ["earth_curvature", "refraction"]}
    without = adjust_block(plain)
    assert without.bundle.known_corrections == {}
    good, bad = _check_rmse(with_corrections), _check_rmse(without)
    print(f"check RMSE as if Cartesian in UTM: with corrections {np.round(good, 3)} m, without {np.round(bad, 3)} m"
          f" (sigma0 {with_corrections.sigma0:.3f} / {without.sigma0:.3f})")
    # The rigorous computation of the same files (ENU frame, refraction left in) is the reference.
    rigorous = adjust_block(_variant(utm_project, tmp_path / "rigorous", None, False))
    reference = _check_rmse(rigorous)
    print(f"check RMSE of the rigorous ENU computation: {np.round(reference, 3)} m")
    # GSD 0.3 m, 0.1 px, base/height 0.4: about 0.1 m in height from the image noise alone.
    assert good[2] < 0.2 and abs(good[2] - reference[2]) < 0.05 and np.all(good[:2] < 0.05)
    assert bad[2] > 3 * good[2]
    assert with_corrections.sigma0 < without.sigma0


def test_corrections_are_not_applied_in_the_default_cartesian_path(utm_project, tmp_path):
    asked = _variant(utm_project, tmp_path / "asked", None, True)
    assert asked.object_space == "cartesian" and asked.computation_frame.kind == "enu"
    bundle = build_bundle(asked)
    assert bundle.known_corrections == {}
    not_asked = _variant(utm_project, tmp_path / "not_asked", None, False)
    np.testing.assert_array_equal(bundle.problem.group("image_points").data,
                                  build_bundle(not_asked).problem.group("image_points").data)
    result = adjust_block(asked, bundle=bundle)
    text = result_files(result)["report.txt"]
    assert "not applied to camera(s) dmc" in text
    # The rigorous path has no earth-curvature error; only the (uncorrected) refraction is left.
    print(f"check RMSE in the ENU frame, refraction not corrected: {np.round(_check_rmse(result), 3)} m")


@pytest.mark.parametrize("crs, found", [("local", '"local"'), ("EPSG:4979", "EPSG:4979")])
def test_map_projection_needs_a_projected_crs(tmp_path, crs, found):
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=3, points_per_image=20, check_points=2), tmp_path)
    toml = (tmp_path / "project.toml").read_text().replace('crs = "local"', f'crs = "{crs}"')
    (tmp_path / "project.toml").write_text(toml.replace("[adjustment]", '[adjustment]\nobject_space = "map_projection"'))
    with pytest.raises(ProjectFormatError) as info:
        read_project(tmp_path)
    assert info.value.column == "adjustment.object_space"
    assert "projected crs" in str(info.value) and found in str(info.value)


def test_object_space_value_is_checked(tmp_path):
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=3, points_per_image=20, check_points=2), tmp_path)
    toml = (tmp_path / "project.toml").read_text().replace('crs = "local"', f'crs = "{UTM}"')
    (tmp_path / "project.toml").write_text(toml.replace("[adjustment]", '[adjustment]\nobject_space = "utm"'))
    with pytest.raises(ProjectFormatError) as info:
        read_project(tmp_path)
    assert info.value.column == "adjustment.object_space"
    assert '"cartesian" | "map_projection"' in str(info.value) and '"utm"' in str(info.value)
