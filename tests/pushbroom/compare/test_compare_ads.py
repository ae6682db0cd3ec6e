"""``pushbroom compare`` on a simulated ADS block (line images of strips) with every model."""

import csv

import numpy as np
import pytest

from pushbroom.cli import main
from pushbroom.compare import compare_block, resolve_models
from pushbroom.empirical import DLTModel
from pushbroom.project import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block, write_ads_project

MODELS = ["rigorous", "rpc", "dlt", "affine", "poly2d"]
SPEC = AdsBlockSpec(strips=2, length_m=800.0, tie_spacing_m=100.0, check_points=8, gnss_rate_hz=100.0,
                    control_points=30, terrain_amplitude_m=100.0, seed=2024)


@pytest.fixture(scope="module")
def sim():
    return simulate_ads_block(SPEC)


@pytest.fixture(scope="module")
def comparison(sim):
    # The RPCs of line images of an aircraft are far from their a priori models (tens to thousands of
    # pixels): accepted here, to compare what the rpc model would give (by default they are unusable).
    return compare_block(sim.block, resolve_models(MODELS, "pushbroom"), [3, 28], rpc_max_fit_error_px=1e9)


def _run(comparison, model, count):
    return next(r for r in comparison.runs if r.model == model and r.control_count == count)


def _planimetry(run):
    return np.hypot(run.ground["check"]["rmse"]["x"], run.ground["check"]["rmse"]["y"])


def test_every_model_is_evaluated_on_the_same_check_points(comparison):
    for model in MODELS:
        run = _run(comparison, model, 28)
        assert run.counts["check_points"] == SPEC.check_points
        assert run.counts["images_fitted"] == run.counts["images"] == 6, (model, run.note)
        assert run.counts["check_points_evaluated"] == SPEC.check_points, (model, run.note)


def test_rigorous_is_at_the_noise_level_and_beats_the_empirical_models(sim, comparison):
    gsd = sim.gsd_m
    for count in (3, 28):
        rigorous = _run(comparison, "rigorous", count)
        # 0.3 px image noise, GNSS/IMU with offsets and drifts, boresight estimated.
        assert _planimetry(rigorous) < 0.5 * gsd
        assert rigorous.ground["check"]["rmse"]["z"] < 1.0 * gsd
        assert max(rigorous.pixels["check"]["rmse"].values()) < 0.6
    rigorous = _run(comparison, "rigorous", 28)
    for model in ("rpc", "dlt", "affine", "poly2d"):
        run = _run(comparison, model, 28)
        assert _planimetry(run) > 3 * _planimetry(rigorous), model
        assert min(run.pixels["check"]["rmse"].values()) > 2.0, model


def test_line_images_defeat_the_per_image_empirical_models(comparison):
    """A line image is a strip of seconds of aircraft motion: no single DLT or affine model holds
    (tens of pixels at the check points), and with 3 control points in the block none can be fitted."""
    for model in ("dlt", "affine"):
        assert _run(comparison, model, 3).counts["images_fitted"] == 0
        run = _run(comparison, model, 28)
        assert max(run.pixels["check"]["rmse"].values()) > 5.0
        assert max(run.pixels["control"]["rmse"].values()) > 5.0  # not even the control fits
    poly = _run(comparison, "poly2d", 28)
    assert np.isnan(poly.ground["check"]["rmse"]["z"])


def test_rpc_reports_its_fit_to_the_a_priori_model(comparison):
    (note,) = [n for n in comparison.notes if n.startswith("rpc:")]
    assert "6 of 6 images" in note and "lon 0, lat 45 deg" in note
    rms = float(note.split("check grid RMS ")[1].split(" px")[0])
    assert rms > 10.0  # an RPC cannot follow the aircraft's attitude within a strip
    assert _run(comparison, "rpc", 3).counts["images_fitted"] >= 1


def test_dlt_errors_match_an_independent_per_line_image_fit(sim, comparison):
    block = sim.block
    run = _run(comparison, "dlt", 28)
    gp = block.ground_points
    xyz = {str(p): x for p, x in zip(gp.ids, gp.xyz)}
    role = {str(p): r for p, r in zip(gp.ids, gp.role)}
    control = set(run.control_ids)
    obs = block.observations
    errors = []
    for image in block.images.ids:
        here = np.asarray(obs.image_ids) == image
        ids = np.asarray(obs.point_ids)[here]
        cr = obs.col_row[here]
        use = np.array([p in control for p in ids])
        model = DLTModel.fit(np.array([xyz[p] for p in ids[use]]), cr[use], SPEC.sigma_px)
        chk = np.array([role.get(p) == "check" for p in ids])
        errors.append(model.project(np.array([xyz[p] for p in ids[chk]])).col_row - cr[chk])
    errors = np.vstack(errors)
    np.testing.assert_allclose(run.pixels["check"]["rmse"]["col"], np.sqrt(np.mean(errors[:, 0] ** 2)), rtol=1e-6)
    np.testing.assert_allclose(run.pixels["check"]["max_abs"]["row"], np.abs(errors[:, 1]).max(), rtol=1e-6)


def test_rigorous_check_errors_against_the_truth(sim, comparison):
    """Adjusted check coordinates are close to the true points (not only to the noisy given ones)."""
    from pushbroom.compare.linescan_engine import evaluate_linescan_rigorous
    from pushbroom.compare.evaluation import ObservationArrays

    block = sim.block
    gp = block.ground_points
    truth = np.array([sim.true_points[str(p)] for p in gp.ids])
    role = np.asarray(gp.role)
    control = np.flatnonzero(role == "control")[:7]
    check = np.flatnonzero(role == "check")
    ground, _, _, _, _ = evaluate_linescan_rigorous(block, ObservationArrays(block), control, check, truth)
    assert np.hypot(ground["check"]["rmse"]["x"], ground["check"]["rmse"]["y"]) < 0.5 * sim.gsd_m


def test_rpc_does_not_depend_on_the_assumed_origin_of_a_local_block(tmp_path):
    folder = tmp_path / "frame"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=3, control_points=30, check_points=12,
                                        points_per_image=30, seed=3), folder)
    block = read_project(folder)
    entries = resolve_models(["rpc"], "frame")
    first = compare_block(block, entries, [20])
    a = first.runs[0]
    b = compare_block(block, entries, [20], local_origin=(120.0, -33.0, 400.0)).runs[0]
    assert a.counts["check_points_evaluated"] == b.counts["check_points_evaluated"] == 12
    # A frame camera is an RPC to 1e-5 px, and the affine refinement absorbs the GNSS/IMU errors
    # of the a priori EO: at the check points about the 0.5 px image noise, as the rigorous model.
    (note,) = [n for n in first.notes if n.startswith("rpc:")]
    assert float(note.split("max ")[1].split(" px")[0]) < 1e-4
    assert max(a.pixels["check"]["rmse"].values()) < 1.2
    assert max(a.ground["check"]["rmse"][k] for k in "xy") < 0.1
    for axis in ("col", "row"):
        assert abs(a.pixels["check"]["rmse"][axis] - b.pixels["check"]["rmse"][axis]) < 1e-3
    for axis in "xyz":
        assert abs(a.ground["check"]["rmse"][axis] - b.ground["check"]["rmse"][axis]) < 1e-3


def test_unusable_rpc_fits_and_exact_fits_are_marked_not_tabulated(sim):
    """Issue 13, item 4: an RPC whose fit to its a priori model is off by 1e3 px was tabulated like a
    result, and an affine model of 4 points per image (8 unknowns, 8 observations) showed 0.000."""
    result = compare_block(sim.block, resolve_models(["rpc", "affine"], "pushbroom"), [4])
    rpc, affine = result.runs
    assert rpc.status == "unusable" and rpc.counts["images_unusable"] == 6 and rpc.counts["images_fitted"] == 0
    assert "RPC unusable: its fit to the a priori model errs by more than 0.5 px" in rpc.note
    assert all(table is None for tables in (rpc.ground, rpc.pixels) for table in tables.values())
    (note,) = [n for n in result.notes if n.startswith("rpc:")]
    assert "6 of them unusable (max error above 0.5 px, --rpc-max-fit-error-px): left out of the rpc model" in note
    assert affine.status == "exact" and affine.counts["images_exact"] == affine.counts["images_fitted"] == 6
    assert affine.ground["control"] is None and affine.pixels["control"] is None
    assert affine.ground["check"]["rmse"]["x"] > 0 and "0 by construction" in affine.note
    from pushbroom.compare.tables import text_report

    text = text_report(result)
    assert "unusable: no image's fit is usable" in text and "   exact    exact" in text


def test_command_on_an_ads_project(sim, tmp_path):
    project = write_ads_project(sim, tmp_path / "ads")
    out = tmp_path / "cmp"
    code = main(["compare", str(project), "--models", "rigorous,rpc,dlt", "--control-counts", "14",
                 "--rpc-refinement", "shift", "--local-origin", "10,50,0", "--out", str(out), "--quiet"])
    assert code == 0
    rows = list(csv.DictReader((out / "compare.csv").read_text().splitlines()))
    assert [r["model"] for r in rows] == ["rigorous", "rpc", "dlt"]
    assert [r["status"] for r in rows] == ["ok", "unusable", "ok"]  # the aircraft's RPCs are not usable
    assert [int(r["check_points_evaluated"]) for r in rows] == [SPEC.check_points, 0, SPEC.check_points]
    assert float(rows[0]["check_rmse_x_m"]) < float(rows[2]["check_rmse_x_m"])
    assert "lon 10, lat 50 deg" in (out / "compare.txt").read_text()
    assert main(["compare", str(project), "--local-origin", "10,50", "--out", str(tmp_path / "x")]) == 2


def test_pushbroom_projects_with_frame_images_are_refused(sim):
    from dataclasses import replace

    from frame.errors import InputError
    from pushbroom.compare import block_kind

    assert block_kind(sim.block) == "pushbroom"
    mixed = replace(sim.block, frame=object())
    with pytest.raises(InputError, match="with frame images as well"):
        compare_block(mixed, resolve_models(["dlt"], "pushbroom"), [7])
