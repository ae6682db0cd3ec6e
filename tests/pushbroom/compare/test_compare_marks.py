"""Issue 13, item 4: compare marks fits without redundancy and unusable fits instead of tabulating them,
and its figures share their scales and leave out the models that were not evaluated."""

import csv
import io

import numpy as np
import pytest

from pushbroom.compare.frame_engine import Comparison, RunResult, run_status
from pushbroom.compare.tables import aggregate, runs_csv, text_report


def _table(value, axes):
    return {"rmse": dict.fromkeys(axes, value), "max_abs": dict.fromkeys(axes, 2 * value), "count": 3}


def _run(model, count, status, vectors=None, control=0.5, check=1.0, fitted=2):
    counts = {"images_fitted": fitted, "images": 2, "check_points_evaluated": 3, "check_points": 3}
    ground = {"control": None if status == "exact" else _table(control, "xyz"), "check": _table(check, "xyz")}
    pixels = {"control": None if status == "exact" else _table(control, ("col", "row")),
              "check": _table(check, ("col", "row"))}
    if status in ("unusable", "not_evaluated"):
        ground, pixels = {"control": None, "check": None}, {"control": None, "check": None}
        counts.update(images_fitted=0, check_points_evaluated=0)
    return RunResult(model, count, 0, ["a"], ground, pixels, counts, f"{model} note",
                     np.zeros((0, 4)) if vectors is None else vectors, 0.1, status)


def test_run_status_of_the_counts_and_tables():
    some = {"control": _table(0.1, "xyz"), "check": None}
    none = {"control": None, "check": None}
    assert run_status(some, none, {"images_fitted": 2, "images_exact": 1}) == "ok"
    assert run_status(some, none, {"images_fitted": 2, "images_exact": 2}) == "exact"
    assert run_status(none, none, {"images_fitted": 0, "images_unusable": 2}) == "unusable"
    assert run_status(none, none, {"images_fitted": 0}) == "not_evaluated"


def test_tables_show_exact_control_and_rows_without_numbers_as_such():
    runs = [_run("dlt", 6, "exact"), _run("rpc", 6, "unusable"), _run("poly2d", 6, "not_evaluated"),
            _run("rigorous", 6, "ok")]
    comparison = Comparison("t", ["rigorous", "dlt", "poly2d", "rpc"], [6], 0, "well distributed", runs)
    text = text_report(comparison)
    lines = {line.split()[0]: line for line in text.splitlines() if line.split()[:2][1:] == ["6"]}
    dlt = [line for line in text.splitlines() if line.startswith("dlt ")]
    assert len(dlt) == 2 and all(line.count("exact") == {True: 6, False: 4}[i == 0] for i, line in enumerate(dlt))
    assert all(" 1.000 " in line and "0.000" not in line for line in dlt)  # the check numbers, no zeros
    assert "unusable: no image's fit is usable (see the notes); left out" in lines["rpc"]
    assert "not evaluated (see the notes)" in lines["poly2d"]
    assert "'exact' = fitted without redundancy" in text
    rows = {row["model"]: row for row in aggregate(comparison)}
    assert rows["dlt"]["status"] == "exact" and np.isnan(rows["dlt"]["control_rmse_x_m"])
    records = list(csv.DictReader(io.StringIO(runs_csv(comparison))))
    assert [r["status"] for r in records] == ["exact", "unusable", "not_evaluated", "ok"]
    assert records[0]["control_rmse_x_m"] == "" and records[0]["check_rmse_x_m"] == "1.000000"


def test_a_row_of_draws_with_one_exact_draw_aggregates_the_others():
    runs = [_run("dlt", 6, "exact"), _run("dlt", 6, "ok", control=0.3)]
    runs[1].repeat = 1
    (row,) = aggregate(Comparison("t", ["dlt"], [6], 2, "random", runs))
    assert row["status"] == "ok" and row["control_rmse_x_m"] == pytest.approx(0.3)


@pytest.fixture
def figures():
    from pushbroom.compare import figures

    if not figures.figures_available():
        pytest.skip("matplotlib (extra 'plots') is not installed")
    return figures


def _vectors(scale, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0, 8000, 20), rng.uniform(0, 6000, 20), rng.normal(0, scale, (20, 2))])


def test_residual_vectors_share_one_scale_and_extent_and_leave_out_what_was_not_evaluated(figures):
    runs = [_run("rigorous", 12, "ok", _vectors(1.0, 1)), _run("affine", 12, "ok", _vectors(300.0, 2)),
            _run("dlt", 12, "not_evaluated"), _run("rpc", 12, "unusable"), _run("rpc", 6, "ok", np.zeros((0, 4)))]
    comparison = Comparison("t", ["rigorous", "dlt", "affine", "rpc"], [6, 12], 0, "well distributed", runs)
    fig = figures.build_residual_figure(comparison)
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "col (px)"]
    assert [ax.get_title(loc="left").split(",")[0] for ax in panels] == ["rigorous", "affine"]
    assert "not shown (not evaluated or unusable, see compare.txt): dlt, rpc" in fig._suptitle.get_text()
    assert panels[0].get_xlim() == panels[1].get_xlim() and panels[0].get_ylim() == panels[1].get_ylim()
    assert panels[0].get_ylim()[0] > panels[0].get_ylim()[1]  # row down
    # one exaggeration: drawn arrow / error is the same number in every panel
    factors = []
    for ax, run in zip(panels, runs[:2]):
        (quiver,) = [c for c in ax.collections if hasattr(c, "U")]
        factors.append(np.asarray(quiver.U) / run.check_vectors[:, 2])
    np.testing.assert_allclose(np.concatenate(factors), factors[0][0], rtol=1e-12)
    import matplotlib.pyplot as plt

    plt.close(fig)
    assert figures.build_residual_figure(Comparison("t", ["dlt"], [6], 0, "x", [_run("dlt", 6, "not_evaluated")])) \
        is None
    files = figures.figure_files(Comparison("t", ["dlt"], [6], 0, "x", [_run("dlt", 6, "exact")]))
    assert sorted(files) == ["rmse_vs_control.png"]  # no check vectors: no empty panel figure


def test_rmse_figure_keeps_each_models_colour_and_shares_the_metre_scale(figures):
    runs = [_run("rigorous", 6, "ok"), _run("rigorous", 12, "ok", check=0.5), _run("dlt", 6, "not_evaluated"),
            _run("dlt", 12, "ok", check=3.0), _run("rpc", 12, "unusable")]
    comparison = Comparison("t", ["rigorous", "dlt", "rpc"], [6, 12], 0, "well distributed", runs)
    fig = figures.build_rmse_figure(comparison)
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "number of control points"]
    assert len(panels) == 3
    colours = {}
    for ax in panels:
        for line in ax.get_lines():
            colours.setdefault(line.get_label(), set()).add(line.get_color())
    assert set(colours) == {"rigorous", "dlt"} and all(len(c) == 1 for c in colours.values())
    assert colours["rigorous"] != colours["dlt"]
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["rigorous", "dlt"]
    assert panels[0].get_ylim() == panels[1].get_ylim()  # planimetry and height: one scale in metres
    assert "not shown (not evaluated or unusable, see compare.txt): rpc" in fig._suptitle.get_text()
    import matplotlib.pyplot as plt

    plt.close(fig)
