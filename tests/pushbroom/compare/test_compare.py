"""The compare engine and command on a simulated frame block with its truth."""

import csv
import io
import math

import numpy as np
import pytest

from frame.errors import InputError
from pushbroom.cli import main
from pushbroom.compare import compare_frame_block, resolve_models, well_distributed
from pushbroom.compare import figures as figures_module
from pushbroom.compare.frame_engine import Comparison, RunResult
from pushbroom.compare.tables import CSV_COLUMNS, aggregate, runs_csv, text_report
from pushbroom.empirical import DLTModel
from pushbroom.project import read_project
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare") / "block"
    spec = FrameBlockSpec(strips=2, images_per_strip=4, control_points=40, check_points=25, points_per_image=40,
                          seed=11)
    simulate_frame_block(spec, folder)
    return folder


@pytest.fixture(scope="module")
def comparison(project):
    block = read_project(project)
    entries = resolve_models(["rigorous", "dlt", "affine", "poly2d"], "frame")
    return compare_frame_block(block, entries, [3, 28])


def _run(comparison, model, count):
    return next(r for r in comparison.runs if r.model == model and r.control_count == count)


def test_models_behave_as_expected_on_a_frame_block(comparison):
    # Rigorous with 3 control points and GNSS/IMU: check points at the level of the noise
    # (0.5 px = 5 cm image noise, 2-3 cm noise of the given coordinates).
    rigorous = _run(comparison, "rigorous", 3)
    assert rigorous.counts["check_points_evaluated"] == 25
    assert max(rigorous.ground["check"]["rmse"]["x"], rigorous.ground["check"]["rmse"]["y"]) < 0.12
    assert rigorous.ground["check"]["rmse"]["z"] < 0.35
    assert max(rigorous.pixels["check"]["rmse"].values()) < 1.2
    # Per-image empirical models cannot be fitted with 3 control points in the whole block.
    for model in ("dlt", "affine", "poly2d"):
        run = _run(comparison, model, 3)
        assert run.counts["images_fitted"] == 0
        assert "needs at least" in run.note
    # 28 control points: the DLT is the exact model of an undistorted frame camera (about the
    # noise), the affine model and the 2D polynomial cannot follow perspective and relief.
    dlt = _run(comparison, "dlt", 28)
    assert dlt.counts["images_fitted"] >= 6
    assert max(dlt.pixels["check"]["rmse"].values()) < 1.5
    affine = _run(comparison, "affine", 28)
    assert min(affine.pixels["check"]["rmse"].values()) > 4 * max(dlt.pixels["check"]["rmse"].values())
    poly = _run(comparison, "poly2d", 28)
    assert math.isnan(poly.ground["check"]["rmse"]["z"]) if poly.ground["check"] else True


def test_dlt_pixel_errors_match_an_independent_per_image_fit(project, comparison):
    """Recompute the DLT check-point pixel errors of one image directly from the files."""
    block = read_project(project)
    run = _run(comparison, "dlt", 28)
    gp = block.ground_points
    xyz = {str(p): x for p, x in zip(gp.ids, gp.xyz)}
    role = {str(p): r for p, r in zip(gp.ids, gp.role)}
    obs = block.observations
    control = set(run.control_ids)
    vectors = []
    for image in block.images.ids:
        here = np.asarray(obs.image_ids) == image
        ids = np.asarray(obs.point_ids)[here]
        cr = obs.col_row[here]
        use = np.array([p in control for p in ids])
        if use.sum() < 6:
            continue
        model = DLTModel.fit(np.array([xyz[p] for p in ids[use]]), cr[use], 0.5)
        chk = np.array([role.get(p) == "check" for p in ids])
        if chk.any():
            predicted = model.project(np.array([xyz[p] for p in ids[chk]])).col_row
            vectors.append(predicted - cr[chk])
    errors = np.vstack(vectors)
    np.testing.assert_allclose(run.pixels["check"]["rmse"]["col"], np.sqrt(np.mean(errors[:, 0] ** 2)), rtol=1e-6)
    np.testing.assert_allclose(run.pixels["check"]["max_abs"]["row"], np.abs(errors[:, 1]).max(), rtol=1e-6)


def test_well_distributed_takes_the_corners_first_and_is_nested():
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), axis=-1).reshape(-1, 2)
    first4 = {tuple(p) for p in g[well_distributed(g, 4)]}
    assert first4 == {(0.0, 0.0), (4.0, 0.0), (0.0, 4.0), (4.0, 4.0)}
    assert list(well_distributed(g, 9)[:4]) == list(well_distributed(g, 4))
    with pytest.raises(InputError, match="exceeds the 25 control points"):
        well_distributed(g, 26)


def test_random_draws_are_reproducible(project):
    block = read_project(project)
    entries = resolve_models(["dlt"], "frame")
    a = compare_frame_block(block, entries, [28], repeat=2, seed=4)
    b = compare_frame_block(block, entries, [28], repeat=2, seed=4)
    assert [r.control_ids for r in a.runs] == [r.control_ids for r in b.runs]
    assert a.runs[0].control_ids != a.runs[1].control_ids
    assert len(a.runs) == 2


def test_bad_requests_are_refused(project):
    block = read_project(project)
    with pytest.raises(InputError, match="unknown model 'linescan'"):
        resolve_models(["dlt", "linescan"], "frame")
    with pytest.raises(InputError, match="unknown model 'dtl'"):
        resolve_models(["dtl"], "frame")
    with pytest.raises(InputError, match="between 1 and the 40 control points of the project, found 41"):
        compare_frame_block(block, resolve_models(["dlt"], "frame"), [3, 41])


def _fake_run(model, count, repeat, rmse_x, max_x):
    table = {"rmse": {"x": rmse_x, "y": 0.0, "z": 0.0}, "max_abs": {"x": max_x, "y": 0.0, "z": 0.0}}
    counts = {"images_fitted": 1, "images": 1, "check_points_evaluated": 1, "check_points": 1}
    return RunResult(model, count, repeat, ["a"], {"control": None, "check": table}, {"control": None, "check": None},
                     counts)


def test_aggregation_over_draws_and_csv():
    runs = [_fake_run("dlt", 7, 0, 3.0, 5.0), _fake_run("dlt", 7, 1, 4.0, 9.0)]
    comparison = Comparison("test", ["dlt"], [7], 2, "random", runs)
    (row,) = aggregate(comparison)
    assert row["check_rmse_x_m"] == pytest.approx(math.sqrt((9 + 16) / 2))
    assert row["check_max_x_m"] == 9.0
    assert math.isnan(row["control_rmse_x_m"])
    rows = list(csv.DictReader(io.StringIO(runs_csv(comparison))))
    assert list(rows[0]) == CSV_COLUMNS
    assert [float(r["check_rmse_x_m"]) for r in rows] == [3.0, 4.0]
    assert rows[0]["control_rmse_x_m"] == ""
    assert "RMSE of check" in text_report(comparison)


def test_command_writes_tables_csv_and_figures(project, tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", str(project), "--models", "rigorous,dlt", "--control-counts", "7,28", "--out", str(out),
                 "--quiet"])
    assert code == 0
    printed = capsys.readouterr()
    assert printed.out == "" and printed.err == ""  # --quiet: nothing but errors and warnings
    rows = list(csv.DictReader((out / "compare.csv").read_text().splitlines()))
    assert [(r["model"], r["control_count"]) for r in rows] == [("rigorous", "7"), ("dlt", "7"), ("rigorous", "28"),
                                                                ("dlt", "28")]
    assert "AVMR of check" in (out / "compare.txt").read_text()
    if figures_module.figures_available():
        for name in ("rmse_vs_control.png", "residual_vectors.png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_command_without_matplotlib_writes_csv_and_says_so(project, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(figures_module, "figures_available", lambda: False)
    out = tmp_path / "cmp"
    assert main(["compare", str(project), "--models", "dlt", "--control-counts", "28", "--out", str(out),
                 "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["compare.csv", "compare.txt"]
    assert "figures need matplotlib: install the extra 'plots'" in capsys.readouterr().err


def test_command_refuses_unavailable_model_with_exit_code_2(project, tmp_path, capsys):
    code = main(["compare", str(project), "--models", "rigorous,rpcs", "--out", str(tmp_path / "x")])
    assert code == 2
    assert "unknown model 'rpcs'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main(["compare", str(project), "--control-counts", "3,x"]) == 2
    assert main(["compare", str(project), "--models", "rpc", "--rpc-max-fit-error-px", "-1", "--out",
                 str(tmp_path / "x")]) == 2
    assert "--rpc-max-fit-error-px: expected a positive number of pixels, found -1.0" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_rounded_control_is_improved_by_the_rigorous_adjustment(project):
    """ISPRS 1980 Table 2 idea: control read from a map (rounded to 2 m) enters as weighted
    observations; the adjusted control is closer to the true map coordinates than the rounded
    values (RMSE step / sqrt(12) = 0.58 m), thanks to GNSS/IMU and the tie points."""
    from pushbroom.compare.frame_engine import _rounded_block

    block = read_project(project)
    rounded = _rounded_block(block, 2.0)
    control = np.asarray(block.ground_points.role) == "control"
    xyz = rounded.ground_points.xyz
    np.testing.assert_allclose(xyz[control], 2.0 * np.round(xyz[control] / 2.0))
    np.testing.assert_array_equal(xyz[~control], block.ground_points.xyz[~control])
    assert np.all(rounded.ground_points.sigma[control] >= 2.0 / np.sqrt(12) - 1e-12)
    entries = resolve_models(["rigorous", "dlt"], "frame")
    result = compare_frame_block(block, entries, [28], round_control=2.0)
    assert "rounded to 2 m" in result.selection
    rigorous, dlt = result.runs
    rounding_rmse = np.sqrt(np.mean((xyz[control] - block.ground_points.xyz[control]) ** 2, axis=0))
    assert np.all(rounding_rmse > 0.45)
    for axis in "xyz":
        assert rigorous.ground["control"]["rmse"][axis] < 0.5 * 2.0 / np.sqrt(12)
    plain = compare_frame_block(block, entries[1:], [28])
    assert dlt.pixels["check"]["rmse"]["col"] > 2 * plain.runs[0].pixels["check"]["rmse"]["col"]


def test_command_exits_3_when_no_model_could_be_fitted_at_all(project, tmp_path, capsys):
    """Issue 11, item 10: every cell '0/8 images' and exit 0."""
    out = tmp_path / "none"
    assert main(["compare", str(project), "--models", "dlt,affine", "--control-counts", "3", "--out", str(out),
                 "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "no model could be fitted and evaluated with the given control (2 run(s))" in err
    assert "dlt with 3 control points:" in err and "needs at least 6 control points" in err
    assert "affine with 3 control points:" in err
    assert not out.exists()
    # One model with a result among failed ones: the tables are written, the failures noted.
    assert main(["compare", str(project), "--models", "dlt,rigorous", "--control-counts", "3", "--out", str(out),
                 "--quiet"]) == 0
    assert "needs at least 6 control points" in (out / "compare.txt").read_text()


def test_an_overflowed_draw_is_shown_as_inf_not_hidden():
    from pushbroom.compare.frame_engine import Comparison, RunResult
    from pushbroom.compare.tables import aggregate, runs_csv, text_report

    def run(rmse_x, repeat):
        table = {"rmse": {"x": rmse_x, "y": 0.1, "z": 0.2}, "max_abs": {"x": rmse_x, "y": 0.1, "z": 0.2}}
        counts = {"images_fitted": 1, "images": 1, "check_points_evaluated": 1, "check_points": 1}
        return RunResult("dlt", 7, repeat, ["c1"], {"control": None, "check": table}, {"control": None, "check": None},
                         counts)

    comparison = Comparison("t", ["dlt"], [7], 2, "random", [run(0.5, 0), run(np.inf, 1)])
    (row,) = aggregate(comparison)
    assert row["check_rmse_x_m"] == np.inf and row["check_max_x_m"] == np.inf
    assert row["check_rmse_y_m"] == pytest.approx(0.1)
    assert "     inf" in text_report(comparison)
    assert ",inf," in runs_csv(comparison)
