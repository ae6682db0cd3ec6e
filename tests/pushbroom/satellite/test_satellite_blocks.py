"""Satellite and RPC blocks adjusted by ``pushbroom adjust`` and by the API, alone and beside frame images.

Simulated projects (``pushbroom simulate satellite``: RPB files or CSM ISDs with known biases),
the real WorldView-1 image of ../shared/data (its rigorous model and its vendor RPC in one block),
and a block of frame and RPC images sharing their points.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import rasterio
from rasterio.transform import RPCTransformer

from frame.block import FrameBlock, FrameCameraSpec, GroundPointTable, ImageObservationTable, ImageTable
from frame.camera import FrameCamera
from frame.collinearity import project_to_focal_plane
from helpers.csv_rows import read_rows
from helpers.shared_data import shared_data
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.cli import main
from pushbroom.rpc.model import GDAL_PIXEL_SHIFT
from pushbroom.satellite.block import SatelliteImages, SatelliteImageTable, SatelliteSensorSpec
from pushbroom.simulate.satellite_block import SatelliteBlockSpec, simulate_satellite_block


def simulate(folder, *options):
    assert main(["simulate", "satellite", "--out", str(folder), *options]) == 0
    return folder


def table(path, key=("image", "parameter"), value="value"):
    header, rows = read_rows(path)
    return {tuple(r[header.index(k)] for k in key): float(r[header.index(value)]) if r[header.index(value)] else np.nan
            for r in rows}


@pytest.fixture(scope="module")
def rigorous_project(tmp_path_factory):
    """Three CSM ISD views, attitude biases of ~2e-5 rad, adjusted once from the command line."""
    folder = simulate(tmp_path_factory.mktemp("isd") / "block", "--kind", "satellite", "--correction", "attitude",
                      "--seed", "4")
    assert main(["adjust", str(folder), "--quiet"]) == 0
    return folder


def test_a_rigorous_block_of_csm_isds_recovers_its_attitude_biases(rigorous_project):
    out = rigorous_project / "out"
    estimated = table(out / "satellite_images.csv")
    sigma = table(out / "satellite_images.csv", value="sigma")
    truth = table(rigorous_project / "truth" / "satellite_truth.csv")
    for image in ("view0", "view1", "view2"):
        for axis in "xyz":
            key = (image, f"attitude_bias_{axis}")
            assert abs(estimated[key] - truth[key]) < 3 * sigma[key], key
        for name in ("attitude_rate_x", "position_offset_z"):  # not estimated by "attitude": exactly 0, sigma 0
            assert estimated[(image, name)] == 0.0 and sigma[(image, name)] == 0.0
        assert sigma[(image, "attitude_bias_x")] < 1e-4  # degrees: the roll is well determined
    report = json.loads((out / "report.json").read_text())
    assert report["counts"]["images"] == 3 and report["counts"]["image_observations"] == 3 * 64
    assert 0.7 < report["sigma0"] < 1.3
    assert report["check"]["rmse"]["x"] < 0.3 and report["check"]["rmse"]["z"] < 1.0
    header, rows = read_rows(out / "residuals.csv")
    assert len(rows) == 3 * 64 and {r[header.index("image")] for r in rows} == {"view0", "view1", "view2"}


def test_the_exported_rpb_is_read_by_gdal_and_projects_the_adjusted_points(rigorous_project):
    out = rigorous_project / "out"
    report = json.loads((out / "report.json").read_text())
    header, points = read_rows(out / "points.csv")
    xyz = {r[0]: [float(r[header.index(c)]) for c in "xyz"] for r in points}
    header, measured = read_rows(rigorous_project / "image_points.csv")
    for entry in report["satellite"]["images"]:
        assert entry["rpc_fit_error_px"] < 0.01
        image = out / "models" / f"{entry['image']}.tif"  # GDAL finds the .rpb beside an image of that name
        with rasterio.open(image, "w", driver="GTiff", width=3000, height=3000, count=1, dtype="uint8"):
            pass
        with rasterio.open(image) as dataset:
            rpcs = dataset.rpcs
        assert rpcs is not None
        rows = [r for r in measured if r[1] == entry["image"]]
        ground = np.array([xyz[r[0]] for r in rows])
        with RPCTransformer(rpcs) as transformer:
            row, col = transformer.rowcol(ground[:, 0], ground[:, 1], ground[:, 2], op=lambda v: v)
        seen = np.column_stack([col, row]) - GDAL_PIXEL_SHIFT
        observed = np.array([[float(r[2]), float(r[3])] for r in rows])
        assert np.sqrt(np.mean((seen - observed) ** 2)) < 0.15  # the image noise is 0.1 px


def test_data_snooping_finds_a_blunder_in_a_satellite_image(tmp_path):
    folder = simulate(tmp_path / "block", "--kind", "satellite", "--seed", "6")
    lines = (folder / "image_points.csv").read_text().splitlines()
    point, image, col, row = lines[20].split(",")
    lines[20] = f"{point},{image},{float(col) + 4.0:.6f},{row}"
    (folder / "image_points.csv").write_text("\n".join(lines) + "\n")
    with open(folder / "project.toml", "a") as toml:
        toml.write("\n[adjustment]\nsnooping = true\n")
    assert main(["adjust", str(folder), "--quiet"]) == 0
    report = json.loads((folder / "out" / "report.json").read_text())
    assert [(b["point"], b["image"]) for b in report["blunders"]] == [(point, image)]
    assert report["blunders"][0]["w"] > 10
    header, rows = read_rows(folder / "out" / "residuals.csv")
    assert "w" in header and "redundancy" in header
    removed = [r for r in rows if (r[0], r[1]) == (point, image)][0]
    assert removed[header.index("v_col")] == ""  # switched off
    w = np.array([float(r[header.index("w")]) for r in rows if r[header.index("w")]])
    assert np.max(np.abs(w)) < 3.29


def test_a_block_of_satellite_images_without_control_exits_3(tmp_path, capsys):
    folder = simulate(tmp_path / "block", "--kind", "rpc")
    header, rows = read_rows(folder / "ground_points.csv")
    text = ",".join(header) + "\n" + "".join(",".join(r[:4]) + ",,,,check\n" for r in rows)
    (folder / "ground_points.csv").write_text(text)
    assert main(["adjust", str(folder), "--quiet"]) == 3
    assert "at least one control point with X and Y" in capsys.readouterr().err
    assert not (folder / "out").exists()


def test_simulate_satellite_refuses_a_correction_of_the_other_kind(tmp_path, capsys):
    assert main(["simulate", "satellite", "--out", str(tmp_path / "x"), "--kind", "rpc", "--correction",
                 "attitude"]) == 2
    assert "--correction: expected one of shift, shift_drift, affine" in capsys.readouterr().err


def test_worldview_rigorous_and_its_vendor_rpc_in_one_project(tmp_path):
    """The real WorldView-1 image twice: as a rigorous satellite image with an attitude bias and as
    an RPC image with a shift; 12 control points seen in both (no tie points: the same rays)."""
    from pushbroom.rpc import read_rpc
    from pushbroom.satellite import read_satellite_metadata
    from pushbroom.geodesy.crs import geodetic_from_ecef
    from pushbroom.linesensor import OrbitCorrections

    xml = shared_data("worldview", "WV01_2012_full_metadata.xml")
    model = read_satellite_metadata(xml).sensor()
    rpc = read_rpc(xml)
    rng = np.random.default_rng(11)
    col = rng.uniform(1000, model.n_cols - 1000, 12)
    row = rng.uniform(1000, model.n_rows - 1000, 12)
    ground = model.localize(col, row, rng.uniform(20.0, 300.0, 12)).xyz
    lon, lat, h = geodetic_from_ecef(ground)
    bias = np.array([4e-6, -3e-6, 2e-6])  # rad: some 2.5 px at 500 km
    trajectory = model.trajectory
    biased = model.with_trajectory(trajectory.with_corrections(OrbitCorrections(
        attitude_bias_rad=bias, reference_time_s=trajectory.corrections.reference_time_s)))
    seen = biased.project(ground)
    assert np.all(seen.ok)
    rpc_col, rpc_row = rpc.project(lon, lat, h)
    shift = (1.5, -2.0)
    (tmp_path / "project.toml").write_text(
        'format = 1\ncrs = "EPSG:4979"\n[defaults]\nimage_sigma = 0.1\n'
        '[[sensors]]\nid = "wv"\ntype = "satellite"\ncorrection = "attitude"\n'
        '[[sensors]]\nid = "wvrpc"\ntype = "rpc"\ncorrection = "shift"\n')
    (tmp_path / "satellite_images.csv").write_text(f"image,sensor,model\nrig,wv,{xml}\nrpc,wvrpc,{xml}\n")
    (tmp_path / "ground_points.csv").write_text("point,x,y,z,sigma_x,sigma_y,sigma_z,role\n" + "".join(
        f"g{k},{lon[k]:.10f},{lat[k]:.10f},{h[k]:.4f},0.02,0.02,0.02,control\n" for k in range(12)))
    (tmp_path / "image_points.csv").write_text("point,image,col,row\n" + "".join(
        f"g{k},rig,{seen.col[k]:.5f},{seen.row[k]:.5f}\ng{k},rpc,{rpc_col[k] + shift[0]:.5f},{rpc_row[k] + shift[1]:.5f}\n"
        for k in range(12)))
    assert main(["adjust", str(tmp_path), "--quiet"]) == 0
    estimated = table(tmp_path / "out" / "satellite_images.csv")
    sigma = table(tmp_path / "out" / "satellite_images.csv", value="sigma")
    for k, axis in enumerate("xyz"):
        key = ("rig", f"attitude_bias_{axis}")
        assert abs(np.radians(estimated[key]) - bias[k]) < max(3 * np.radians(sigma[key]), 2e-8), key
    assert abs(estimated[("rpc", "a0")] - shift[0]) < 0.01 and abs(estimated[("rpc", "b0")] - shift[1]) < 0.01
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    errors = {e["image"]: e["rpc_fit_error_px"] for e in report["satellite"]["images"]}
    assert errors["rpc"] == 0.0 and errors["rig"] < 0.2  # a shift is exact; the WorldView fit is within 0.1 px


def test_frame_and_rpc_images_in_one_block():
    """Two frame images at 2000 m and three RPC views of the same points: one adjustment, the RPC
    shifts and the frame orientation both recovered."""
    sim = simulate_satellite_block(SatelliteBlockSpec(kind="rpc", correction="shift", grid=8, noise_px=0.05, seed=7))
    spec = FrameCameraSpec("dmc", 120.0, 0.012, 7680, 13824)
    camera = FrameCamera.from_spec(spec)
    centre = sim.ground_xyz.mean(axis=0)
    positions = np.array([[centre[0] - 400.0, centre[1], 2000.0], [centre[0] + 400.0, centre[1], 2000.0]])
    rng = np.random.default_rng(3)
    observations = []
    for k, position in enumerate(positions):
        xy, in_front, _ = project_to_focal_plane(sim.ground_xyz, position, np.eye(3), spec.focal_length_mm)
        col_row = camera.focal_plane_to_pixel(xy) + rng.normal(0, 0.3, xy.shape)
        inside = in_front & np.all((col_row > 0) & (col_row < [spec.width - 1, spec.height - 1]), axis=1)
        observations += [(p, f"frame{k}", c, r) for p, (c, r) in zip(sim.point_ids[inside], col_row[inside])]
    assert len(observations) > 80
    sat_obs = ImageObservationTable(np.array([o[0] for o in sim.observations]), np.array([o[1] for o in sim.observations]),
                                    np.array([[o[2], o[3]] for o in sim.observations]), np.full(len(sim.observations), 0.05))
    satellite = SatelliteImages({"sat": SatelliteSensorSpec("sat", "rpc", "shift")},
                                SatelliteImageTable(np.array(sim.image_ids), np.array(["sat"] * 3), [None] * 3, sim.models),
                                sat_obs)
    corners = [0, 7, 56, 63]
    block = FrameBlock(
        name="frame and rpc", crs="EPSG:4979", cameras={"dmc": spec},
        images=ImageTable(np.array(["frame0", "frame1"]), np.array(["dmc", "dmc"]),
                          positions + rng.normal(0, 0.5, (2, 3)), np.zeros((2, 3)), np.full((2, 3), np.nan),
                          np.full((2, 3), np.nan)),
        ground_points=GroundPointTable(sim.point_ids[corners], sim.ground_xyz[corners], np.full((4, 3), 0.01),
                                       np.array(["control"] * 4)),
        observations=ImageObservationTable(np.array([o[0] for o in observations]), np.array([o[1] for o in observations]),
                                           np.array([[o[2], o[3]] for o in observations]), np.full(len(observations), 0.3)),
        computation_frame=sim.frame, satellite=satellite)
    result = adjust_project_block(block)
    assert result.converged and 0.7 < result.sigma0 < 1.3
    part = result.components["satellite"]
    for image, bias in zip(part.images, sim.truth):
        assert np.all(np.abs(image.values[[0, 3]] - bias[[0, 3]]) < 0.05)
    np.testing.assert_allclose(result.eo_position, positions, atol=0.3)  # GNSS free: the points place them
    assert np.max(np.abs(result.eo_opk_rad)) < 1e-3
    assert len(result.residuals_px) == len(observations) and len(part.residuals_px) == len(sim.observations)


def test_pushbroom_strips_and_rpc_images_in_one_block():
    """A simulated ADS block (its local frame taken as the east-north-up frame of a place) and two RPC
    views of its points: one adjustment, the RPC shifts recovered, the check points as good as
    without the satellite images."""
    from dataclasses import replace

    from pushbroom.geodesy.crs import ComputationFrame, geodetic_from_ecef
    from pushbroom.georef.adapters import SatelliteSensor
    from pushbroom.linescan.bundle import adjust_linescan_block
    from pushbroom.rpc.fit import fit_rpc_to_sensor
    from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block
    from pushbroom.simulate.satellite_block import satellite_views

    ads = simulate_ads_block(AdsBlockSpec(strips=2, length_m=800.0, tie_spacing_m=200.0, check_points=6, seed=5))
    frame = ComputationFrame.enu_at("EPSG:4979", 13.5, 39.75, 0.0)
    ids = np.array(sorted(ads.true_points))
    xyz = np.array([ads.true_points[p] for p in ids])
    lon, lat, h = geodetic_from_ecef(xyz @ frame.frame_from_ecef + frame.origin_ecef_m)
    spec = SatelliteBlockSpec(kind="rpc", pitch_deg=(-15.0, 15.0), target_lon_deg=float(lon.mean()),
                              target_lat_deg=float(lat.mean()))
    rng = np.random.default_rng(8)
    models, observations, shifts = [], [], []
    for k, view in enumerate(satellite_views(spec)):
        rpc, _ = fit_rpc_to_sensor(SatelliteSensor(view), (h.min() - 100.0, h.max() + 100.0))
        shift = rng.uniform(-3.0, 3.0, 2)
        col, row = rpc.project(lon, lat, h)
        observations += [(p, f"sat{k}", c + shift[0] + rng.normal(0, 0.05), r + shift[1] + rng.normal(0, 0.05))
                         for p, c, r in zip(ids, col, row)]
        models.append(rpc)
        shifts.append(shift)
    satellite = SatelliteImages(
        {"sat": SatelliteSensorSpec("sat", "rpc", "shift")},
        SatelliteImageTable(np.array(["sat0", "sat1"]), np.array(["sat", "sat"]), [None, None], models),
        ImageObservationTable(np.array([o[0] for o in observations]), np.array([o[1] for o in observations]),
                              np.array([[o[2], o[3]] for o in observations]), np.full(len(observations), 0.05)))
    alone = adjust_linescan_block(replace(ads.block, computation_frame=frame))
    both = adjust_project_block(replace(ads.block, computation_frame=frame, satellite=satellite))
    assert both.converged and 0.7 < both.sigma0 < 1.3
    part = both.components["satellite"]
    for image, shift in zip(part.images, shifts):
        # the ADS block's control (4 corners) places the ground: the shifts to a few hundredths of a pixel
        assert np.all(np.abs(image.values[[0, 3]] - shift) < 3 * image.sigma[[0, 3]] + 1e-3)
        assert np.all(image.sigma[[0, 3]] < 0.05)
    for axis in "xyz":
        assert both.check["rmse"][axis] < 1.2 * alone.check["rmse"][axis] + 0.01
    assert both.boresight_rad is not None and len(part.residuals_px) == len(observations)
