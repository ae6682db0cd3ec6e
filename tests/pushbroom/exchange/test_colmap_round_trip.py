"""A simulated block exported to COLMAP (text and binary) and read back gives the same adjustment to
1e-9 m, with a plain camera and with a calibrated radial-tangential one; an adjusted block exported
to COLMAP reprojects, by COLMAP's own formulas, to its image residuals."""

from __future__ import annotations

import numpy as np
import pytest

from helpers.colmap_projection import colmap_pixel, distorted, normalised
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.cli import main
from pushbroom.exchange import ConvertOptions, convert, write_conversion
from pushbroom.exchange.colmap_binary import read_binary_model
from pushbroom.exchange.colmap_model import check_model
from pushbroom.project import read_project
from pushbroom.simulate.frame_block import FrameBlockSpec, simulate_frame_block

DISTORTION = {"k1": -0.06, "k2": 0.015, "p1": 2e-4, "p2": -1.5e-4}


def _spec(distortion="none"):
    return FrameBlockSpec(strips=2, images_per_strip=6, points_per_image=80, control_points=8, check_points=6,
                          gnss_imu=False, margin_px=60.0, distortion=distortion,
                          distortion_values=DISTORTION if distortion != "none" else {}, seed=9)


@pytest.fixture(scope="module", params=["none", "radial_tangential"])
def original(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"original_{request.param}")
    simulate_frame_block(_spec(request.param), folder)
    if request.param != "none":  # a calibrated camera: the known distortion, fixed
        toml = (folder / "project.toml").read_text().replace('self_calibration = "none"',
                                                             'self_calibration = "radial_tangential"')
        toml += "\n[cameras.self_calibration_values]\n" + "".join(f"{k} = {v!r}\n" for k, v in DISTORTION.items())
        (folder / "project.toml").write_text(toml)
    return folder


def _by_id(ids, values):
    return dict(zip([str(i) for i in ids], np.asarray(values)))


@pytest.mark.parametrize("kind", ["colmap-text", "colmap-binary"])
def test_colmap_round_trip_gives_the_same_adjustment(original, tmp_path, kind):
    model = tmp_path / "model"
    write_conversion(convert(original, model, target_format=kind))
    back = tmp_path / "back"
    options = ConvertOptions(pixel_size_mm=0.012, ground_points=original / "ground_points.csv")
    write_conversion(convert(model, back, options=options))
    first, second = read_project(original), read_project(back)
    assert second.cameras["dmc"].self_calibration == first.cameras["dmc"].self_calibration
    a, b = adjust_project_block(first), adjust_project_block(second)
    assert a.converged and b.converged and a.iterations == b.iterations
    ea, eb = _by_id(first.images.ids, a.eo_position), _by_id(second.images.ids, b.eo_position)
    assert ea.keys() == eb.keys()
    assert max(np.max(np.abs(ea[k] - eb[k])) for k in ea) < 1e-9
    oa, ob = _by_id(first.images.ids, a.eo_opk_rad), _by_id(second.images.ids, b.eo_opk_rad)
    assert max(np.max(np.abs(oa[k] - ob[k])) for k in oa) < 1e-12
    pa, pb = _by_id(a.bundle.point_ids, a.points_xyz), _by_id(b.bundle.point_ids, b.points_xyz)
    assert pa.keys() == pb.keys()
    assert max(np.max(np.abs(pa[k] - pb[k])) for k in pa) < 1e-9
    assert abs(a.sigma0 - b.sigma0) < 1e-9 * a.sigma0
    assert b.check is not None and a.check["rmse"] == pytest.approx(b.check["rmse"], abs=1e-9)


def test_adjusted_export_reprojects_to_the_residuals(original, tmp_path):
    project = tmp_path / "project"
    import shutil

    shutil.copytree(original, project)
    assert main(["adjust", str(project), "--quiet"]) == 0
    assert main(["convert", str(project), str(tmp_path / "model"), "--adjusted", "--to-format", "colmap-binary"]) == 0
    model = read_binary_model(tmp_path / "model")
    check_model(model)
    camera = model.cameras
    residuals = np.genfromtxt(project / "out" / "residuals.csv", delimiter=",", names=True, dtype=None, encoding=None)
    v = {(str(p), str(i)): (c, r) for p, i, c, r in zip(residuals["point"], residuals["image"], residuals["v_col"],
                                                        residuals["v_row"])}
    names = dict(zip(model.images.ids.tolist(), model.images.names.tolist()))
    ids = np.genfromtxt(tmp_path / "model" / "project_ids.csv", delimiter=",", names=True, dtype=None, encoding=None)
    point_name = {int(c): str(p) for k, c, p in zip(ids["kind"], ids["colmap_id"], ids["project_id"]) if k == "point"}
    checked = 0
    for k, point3d in enumerate(model.points.ids):
        a, b = model.points.track_start[k], model.points.track_start[k + 1]
        for image_id, index in zip(model.points.track_image[a:b], model.points.track_point2d[a:b]):
            i = int(np.flatnonzero(model.images.ids == image_id)[0])
            observed = model.images.xy[model.images.points2d_start[i] + index]
            c = int(np.flatnonzero(camera.ids == model.images.camera_ids[i])[0])
            pixel, depth = colmap_pixel(str(camera.models[c]), camera.params[c], model.images.quaternion_wxyz[i],
                                        model.images.translation[i], model.points.xyz[k][None])
            expected = v[(point_name[int(point3d)], names[int(image_id)])]
            # residuals.csv: v = adjusted - measured, 4 decimals; points.csv coordinates: 4 decimals (0.1 mm).
            # With a distortion the project's residual is taken in the ideal image (the correction of the
            # measured point against the ideal projection) and COLMAP's in the distorted one: the two differ
            # by the Jacobian J of the distortion, COLMAP's residual = J v (to second order, 1e-5 px here).
            u, w, _ = normalised(model.images.quaternion_wxyz[i], model.images.translation[i], model.points.xyz[k][None])
            h = 1e-7
            columns = [(np.array(distorted(str(camera.models[c]), camera.params[c], u + du, w + dw))
                        - np.array(distorted(str(camera.models[c]), camera.params[c], u - du, w - dw)))[:, 0] / (2 * h)
                       for du, dw in ((h, 0.0), (0.0, h))]
            np.testing.assert_allclose(pixel[0] - observed, np.column_stack(columns) @ np.array(expected), atol=2e-3)
            assert depth[0] > 0
            checked += 1
    assert checked > 500
    assert np.all(model.points.error >= 0) and np.all(model.points.error < 2.5)
