"""The statistics part of report.json and report.txt (issue 12, item 4): numbers against the core and the files.

The control listing is checked against the written points.csv and the given ground_points.csv
(adjusted - given, recomputed here), the group table against the core's statistics object, the
largest w-tests against the core's tests (the maximum |w| of each group and Baarda's MDB formula),
the sigma0 line against v'Pv and r; "fixed" for a fixed focal length and "not run" for data
snooping switched off; the same writer serves frame, line-scanner and satellite blocks.
"""

import csv
import io
import json

import numpy as np
import pytest

from frame.adjustment.reliability import DELTA0
from frame.bundle import adjust_block
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.project import read_project
from pushbroom.project.linescan_outputs import linescan_result_files
from pushbroom.project.outputs import result_files
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block
from pushbroom.simulate.ads_block import demo_ads_spec, simulate_ads_block, write_ads_project
from pushbroom.simulate.satellite_block import write_satellite_project

STATISTICS_KEYS = {"sigma0_definition", "groups", "variance_components", "control_points", "check_points",
                   "largest_w", "data_snooping"}
REQUIRED_KEYS = {"format", "converged", "iterations", "seconds", "sigma0", "redundancy", "counts", "image_residuals",
                 "control", "check", "blunders"}


def _rows(text):
    return {row["point"]: row for row in csv.DictReader(io.StringIO(text))}


@pytest.fixture(scope="module")
def frame_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report_statistics") / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5,
                                        check_points=4, seed=11), folder)
    block = read_project(folder)
    result = adjust_block(block)
    files = result_files(result)
    return folder, block, result, files, json.loads(files["report.json"])


def test_report_json_keeps_the_required_keys_and_adds_the_statistics(frame_run):
    *_, report = frame_run
    assert REQUIRED_KEYS | STATISTICS_KEYS <= set(report)


def test_control_listing_is_adjusted_minus_given_with_the_points_posterior_sigma(frame_run):
    folder, block, result, files, report = frame_run
    given = _rows((folder / "ground_points.csv").read_text())
    adjusted = _rows(files["points.csv"])
    control = [p for p, row in given.items() if row["role"] == "control"]
    check = [p for p, row in given.items() if row["role"] == "check"]
    assert sorted(r["point"] for r in report["control_points"]) == sorted(control)
    assert sorted(r["point"] for r in report["check_points"]) == sorted(check)
    for key in ("control_points", "check_points"):
        for row in report[key]:
            a, g = adjusted[row["point"]], given[row["point"]]
            for axis in "xyz":
                # points.csv holds 4 decimals: the listing agrees with it to its rounding
                assert row["difference_m"][axis] == pytest.approx(float(a[axis]) - float(g[axis]), abs=6e-5)
                assert row["sigma_m"][axis] == pytest.approx(float(a[f"sigma_{axis}"]), abs=6e-5)
                assert row["sigma_m"][axis] > 0
    # the ISPRS table is the RMSE of the listing
    d = np.array([[r["difference_m"][a] for a in "xyz"] for r in report["check_points"]])
    assert [report["check"]["rmse"][a] for a in "xyz"] == pytest.approx(np.sqrt(np.mean(d**2, axis=0)), abs=2e-6)


def test_control_listing_carries_the_w_test_of_each_coordinate_observation(frame_run):
    _, _, result, _, report = frame_run
    stats = result.statistics
    tests = stats.tests["control_points"]
    ids = list(np.asarray(stats.labels["control_points"]["point"], dtype=str))
    for row in report["control_points"]:
        k = ids.index(row["point"])
        assert [row["w"][a] for a in "xyz"] == pytest.approx(tests.w[k], abs=1e-3)
        # w = v / (sigma sqrt(r)) with v = adjusted - given (the control observation's residual)
        sigma = result.bundle.problem.group("control_points").sigma[k]
        v = np.array([row["difference_m"][a] for a in "xyz"])
        assert [row["w"][a] for a in "xyz"] == pytest.approx(v / (sigma * np.sqrt(tests.redundancy[k])), abs=2e-3)


def test_group_table_equals_the_statistics_object(frame_run):
    _, _, result, files, report = frame_run
    stats = result.statistics
    assert [g["label"] for g in report["groups"]] == [g.label for g in stats.groups]
    assert {"GNSS positions", "IMU attitudes", "control points"} <= {g["label"] for g in report["groups"]}
    for row, g in zip(report["groups"], stats.groups):
        assert row["count"] == g.count
        assert row["redundancy"] == pytest.approx(g.redundancy, abs=1e-3)
        assert row["redundancy_share"] == pytest.approx(g.redundancy / g.count, abs=1e-4)
        assert row["rms_normalized"] == pytest.approx(g.rms_normalized, abs=1e-4)
        assert row["variance_component"] == pytest.approx(g.weighted_square_sum / g.redundancy, abs=1e-4)
        assert "variance_factor" not in row  # not estimated
        line = next(t for t in files["report.txt"].splitlines() if t.strip().startswith(g.label))
        assert line.split()[-4:] == [f"{g.redundancy:.1f}", f"{g.redundancy / g.count:.3f}", f"{g.rms_normalized:.3f}",
                                     f"{g.weighted_square_sum / g.redundancy:.3f}"]
    assert sum(g["redundancy"] for g in report["groups"]) == pytest.approx(report["redundancy"], abs=0.01)


def test_sigma0_is_defined_with_its_global_test(frame_run):
    _, _, result, files, report = frame_run
    d = report["sigma0_definition"]
    assert d["sigma0"] == pytest.approx(np.sqrt(d["weighted_square_sum"] / d["redundancy"]), rel=1e-5)
    assert d["redundancy"] == d["observations"] - d["unknowns"] == report["redundancy"]
    assert d["global_test"]["lower"] < d["global_test"]["statistic"] < d["global_test"]["upper"]
    assert d["global_test"]["passed"] is True
    text = files["report.txt"]
    assert f"sigma0 a posteriori = sqrt(v'Pv / r) = sqrt({d['weighted_square_sum']:.4g} / {d['redundancy']}) = " \
           f"{d['sigma0']:.4f} (a priori 1; r = n - u = {d['observations']} - {d['unknowns']})" in text
    assert "global test v'Pv / sigma0^2 ~ chi2(" in text and ": passed" in text


def test_largest_w_of_every_group_with_their_mdb(frame_run):
    _, _, result, _, report = frame_run
    stats = result.statistics
    by_label = {g["group"]: g for g in report["largest_w"]}
    assert set(by_label) == {g.label for g in stats.groups}
    for g in stats.groups:
        entry = by_label[g.label]
        tests = stats.tests[g.residual_group]
        w = tests.w[np.asarray(g.rows)[:, None], np.asarray(g.components)[None, :]]
        magnitudes = [abs(item["w"]) for item in entry["largest"]]
        assert len(magnitudes) == min(10, int(np.isfinite(w).sum()))
        assert magnitudes == sorted(magnitudes, reverse=True)
        assert magnitudes[0] == pytest.approx(np.nanmax(np.abs(w)), abs=1e-3)
    # Baarda's MDB of an image coordinate: delta0 sigma / sqrt(r), sigma the a priori one (mm, reported in um)
    sigma_mm = result.bundle.problem.group("image_points").sigma
    image = by_label["image points, camera dmc"]
    labels = stats.labels["image_points"]
    for item in image["largest"]:
        row = next(i for i in range(len(labels["point"])) if labels["point"][i] == item["observation"]["point"]
                   and labels["image"][i] == item["observation"]["image"])
        comp = "xy".index(item["component"])
        assert item["unit"] == "um"
        r = stats.tests["image_points"].redundancy[row, comp]
        assert item["redundancy_number"] == pytest.approx(r, abs=1e-4)
        assert item["mdb"] == pytest.approx(1000 * DELTA0 * sigma_mm[row, comp] / np.sqrt(r), rel=1e-5)
        assert item["residual"] == pytest.approx(1000 * stats.residuals["image_points"][row, comp], abs=1e-5)


def test_untested_observations_never_rank_among_the_largest_w(tmp_path):
    """A control point seen in no image has no redundancy: its w is untested (nan) and must not
    be listed above tested ones (nan once ranked as |w| = 1)."""
    folder = tmp_path / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5,
                                        check_points=4, seed=11), folder)
    with open(folder / "ground_points.csv", "a") as points:
        points.write("unseen,1500.0,1500.0,100.0,0.02,0.02,0.03,control\n")
    report = json.loads(result_files(adjust_block(read_project(folder)))["report.json"])
    control = next(g for g in report["largest_w"] if g["group"] == "control points")
    assert control["tested"] == 3 * 5 and len(control["largest"]) == 10
    assert all(item["w"] is not None and item["observation"]["point"] != "unseen" for item in control["largest"])
    magnitudes = [abs(item["w"]) for item in control["largest"]]
    assert magnitudes == sorted(magnitudes, reverse=True)


def test_fixed_values_say_fixed_and_snooping_off_says_not_run(frame_run):
    _, _, result, files, report = frame_run
    text = files["report.txt"]
    assert "f = 120.00000 fixed" in text
    assert "+- 0.00000" not in text
    assert "Blunders: 0" not in text
    assert "Data snooping: not run" in text
    assert report["data_snooping"] == {"run": False, "critical_value": 3.29, "removed": 0}
    assert report["blunders"] == []


def test_snooping_that_ran_lists_what_it_removed(tmp_path):
    folder = tmp_path / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5,
                                        check_points=2, blunders=2, blunder_px=25.0, seed=3), folder)
    text = (folder / "project.toml").read_text()
    assert "snooping = false" in text
    (folder / "project.toml").write_text(text.replace("snooping = false", "snooping = true"))
    files = result_files(adjust_block(read_project(folder)))
    report = json.loads(files["report.json"])
    assert report["data_snooping"]["run"] is True
    assert report["data_snooping"]["removed"] == len(report["blunders"]) >= 2
    assert f"Data snooping (|w| > 3.29): {len(report['blunders'])} observation(s) removed" in files["report.txt"]
    assert "not run" not in files["report.txt"]


def test_variance_components_report_the_estimated_factors(tmp_path):
    folder = tmp_path / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=5, points_per_image=40, control_points=5,
                                        check_points=2, sigma_px=1.0, seed=4), folder)
    text = (folder / "project.toml").read_text()
    assert "image_sigma = 1.0" in text and "[adjustment]" in text
    text = text.replace("image_sigma = 1.0", "image_sigma = 0.5").replace("[adjustment]",
                                                                         "[adjustment]\nvariance_components = true")
    (folder / "project.toml").write_text(text)
    result = adjust_block(read_project(folder))
    files = result_files(result)
    report = json.loads(files["report.json"])
    estimate = result.statistics.variance_components
    assert report["variance_components"]["factors"] == pytest.approx(estimate.as_dict(), abs=1e-4)
    for row in report["groups"]:
        assert row["variance_factor"] == pytest.approx(estimate.as_dict()[row["label"]], abs=1e-4)
    # simulated with 1.0 px, given 0.5 px: the image factor is about 4
    image = next(r for r in report["groups"] if r["label"].startswith("image points"))
    assert 3.0 < image["variance_factor"] < 5.5
    assert "factor" in files["report.txt"] and "variance components estimated in" in files["report.txt"]


@pytest.fixture(scope="module")
def ads_report(tmp_path_factory):
    folder = write_ads_project(simulate_ads_block(demo_ads_spec()), tmp_path_factory.mktemp("ads") / "block")
    result = adjust_project_block(read_project(folder))
    files = linescan_result_files(result)
    return result, files, json.loads(files["report.json"])


def test_line_scanner_blocks_report_through_the_same_writer(ads_report):
    result, files, report = ads_report
    assert REQUIRED_KEYS | STATISTICS_KEYS <= set(report)
    assert [g["label"] for g in report["groups"]] == [g.label for g in result.statistics.groups]
    assert any(g["label"].startswith("line image points, sensor") for g in report["groups"])
    listing = {r["point"]: r for r in report["control_points"]}
    for k, point in enumerate(result.control_points.ids):
        assert [listing[point]["difference_m"][a] for a in "xyz"] == pytest.approx(
            result.points_xyz[list(result.bundle.point_ids).index(point)] - result.control_points.given[k], abs=1e-6)
    assert "Data snooping: not run" in files["report.txt"]
    assert "sigma0 a posteriori = sqrt(v'Pv / r)" in files["report.txt"]


@pytest.mark.parametrize("model", ["orientation_fixes", "polynomial"])
def test_trajectory_observations_are_named_by_strip_and_time_or_fix(tmp_path, model):
    """The largest w-tests of the trajectory groups name their observations (they crashed the
    writer before: a group without ids gave numbers where the table joins texts)."""
    from dataclasses import replace

    folder = write_ads_project(simulate_ads_block(replace(demo_ads_spec(), model=model)), tmp_path / "block")
    block = read_project(folder)
    strips = {strip.id for strip in block.strips}
    files = linescan_result_files(adjust_project_block(block))
    report = json.loads(files["report.json"])
    groups = {g["group"]: g for g in report["largest_w"]}
    if model == "orientation_fixes":
        fixes = groups["orientation fixes, positions"]["largest"]
        assert fixes and all(set(item["observation"]) == {"fix"} for item in fixes)
        assert all(item["observation"]["fix"].split(":")[0] in strips for item in fixes)  # strip:index
        smooth = groups["smoothness of the fixes"]["largest"]
        assert smooth and all(" - " in item["observation"]["fixes"] for item in smooth)
    else:
        samples = groups["trajectory samples, positions"]["largest"]
        assert samples and all(set(item["observation"]) == {"strip", "time_s"} for item in samples)
        assert {item["observation"]["strip"] for item in samples} <= strips
        for item in samples:
            float(item["observation"]["time_s"])
    assert "    row " not in files["report.txt"]


def test_satellite_blocks_report_through_the_same_writer(tmp_path):
    write_satellite_project(tmp_path / "sat")
    result = adjust_project_block(read_project(tmp_path / "sat"))
    files = result_files(result)
    report = json.loads(files["report.json"])
    assert REQUIRED_KEYS | STATISTICS_KEYS <= set(report)
    labels = [g["label"] for g in report["groups"]]
    assert any(label.startswith("RPC image points") for label in labels) and "control points" in labels
    rpc = next(g for g in report["largest_w"] if g["group"].startswith("RPC image points"))
    assert rpc["largest"] and all(item["unit"] == "px" for item in rpc["largest"])
    assert len(report["check_points"]) == 8
