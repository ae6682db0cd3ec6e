"""Figures of a comparison (PNG), with matplotlib from the optional extra ``plots``.

- ``rmse_vs_control.png``: check-point RMSE against the number of control points, one line per
  model: planimetry sqrt(RMSE_X^2 + RMSE_Y^2) and height RMSE_Z in metres (one scale for both),
  and image sqrt(RMSE_col^2 + RMSE_row^2) in pixels (logarithmic axes: the models differ by
  orders of magnitude).
- ``residual_vectors.png``: for every model, at the largest control count it could be
  evaluated with, the error vector (predicted - measured) of every check observation drawn at
  its measured position in the image (col right, row down): one image extent and one stated
  exaggeration for all panels, with a key arrow, so that the panels compare.

Every model keeps its colour in both figures; models that were not evaluated, or whose fits
were all unusable, are left out (the title names them; the tables give the reasons).

:func:`figures_available` says whether matplotlib is installed; :func:`figure_files` returns the
PNG bytes by file name.
"""

from __future__ import annotations

import numpy as np

from ..figure_canvas import figures_available, new_figure, png_bytes
from .frame_engine import Comparison
from .tables import aggregate

__all__ = ["figures_available", "figure_files", "build_rmse_figure", "build_residual_figure", "MISSING_MESSAGE"]

MISSING_MESSAGE = ("figures need matplotlib: install the extra 'plots' "
                   "(pip install pushbroom-orientation[plots]); the tables and the CSV were written")


def _model_colours(comparison: Comparison) -> dict:
    """One colour per model, the same in every panel and figure (matplotlib's cycle, by model order)."""
    return {model: f"C{i % 10}" for i, model in enumerate(comparison.models)}


def build_rmse_figure(comparison: Comparison):
    """The matplotlib figure of ``rmse_vs_control.png`` (module docstring)."""
    rows = [r for r in aggregate(comparison) if r["status"] in ("ok", "exact")]  # unusable rows have no numbers
    colours = _model_colours(comparison)
    fig = new_figure(14, 4.6, dpi=110, layout="constrained")
    axes = fig.subplots(1, 3, sharex=True)
    axes[1].sharey(axes[0])  # planimetry and height in metres on one scale
    quantities = [
        ("planimetry (m)", lambda r: np.hypot(r["check_rmse_x_m"], r["check_rmse_y_m"])),
        ("height (m)", lambda r: r["check_rmse_z_m"]),
        ("image (px)", lambda r: np.hypot(r["check_rmse_col_px"], r["check_rmse_row_px"])),
    ]
    plotted = {}
    for ax, (label, value) in zip(axes, quantities):
        for model in comparison.models:
            mine = [r for r in rows if r["model"] == model]
            x = np.array([r["control_count"] for r in mine], dtype=float)
            y = np.array([value(r) for r in mine], dtype=float)
            good = np.isfinite(y) & (y > 0)
            if np.any(good):
                plotted[model] = ax.plot(x[good], y[good], marker="o", color=colours[model], label=model)[0]
        if not ax.lines:
            ax.text(0.5, 0.5, "no model evaluated", transform=ax.transAxes, ha="center")
        ax.set_xlabel("number of control points")
        ax.set_ylabel(f"RMSE at check points, {label}")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_xticks(sorted(set(comparison.control_counts)))
    models = [m for m in comparison.models if m in plotted]
    if models:
        fig.legend([plotted[m] for m in models], models, loc="outside lower center", ncol=len(models), frameon=False)
    left_out = [m for m in comparison.models if m not in plotted]
    title = f"{comparison.project_name}: check-point RMSE ({comparison.selection} control)"
    if left_out:
        title += f"\nnot shown (not evaluated or unusable, see compare.txt): {', '.join(left_out)}"
    fig.suptitle(title)
    return fig


def _round_length(value: float) -> float:
    """1, 2 or 5 times a power of ten, near ``value`` (a key arrow's length)."""
    exponent = np.floor(np.log10(value))
    mantissa = value / 10**exponent
    return float((1.0 if mantissa < 1.5 else 2.0 if mantissa < 3.5 else 5.0) * 10**exponent)


def build_residual_figure(comparison: Comparison):
    """The matplotlib figure of ``residual_vectors.png``: the check-point error vectors of every
    evaluated model on one scale and one image extent; None when no model has check observations
    to draw."""
    runs = {}
    for model in comparison.models:
        mine = [r for r in comparison.runs if r.model == model and r.status in ("ok", "exact")
                and len(r.check_vectors)]
        if mine:
            runs[model] = max(mine, key=lambda r: (r.control_count, -r.repeat))
    if not runs:
        return None
    colours = _model_colours(comparison)
    vectors = np.vstack([r.check_vectors for r in runs.values()])
    low, high = vectors[:, :2].min(axis=0), vectors[:, :2].max(axis=0)
    extent = max(float(np.max(high - low)), 1.0)
    pad = 0.06 * extent
    # One exaggeration for every panel: the median of the models' typical (90th percentile)
    # error is drawn 8 % of the image long; a model far worse shows arrows across its panel.
    typical = [float(np.percentile(np.hypot(r.check_vectors[:, 2], r.check_vectors[:, 3]), 90)) for r in runs.values()]
    typical = [t for t in typical if t > 0] or [1.0]
    factor = 0.08 * extent / float(np.median(typical))
    key_px = _round_length(float(np.median(typical)))
    fig = new_figure(4.2 * len(runs) + 0.6, 4.9, dpi=110, layout="constrained")
    axes = fig.subplots(1, len(runs), squeeze=False, sharex=True, sharey=True)
    for ax, (model, run) in zip(axes[0], runs.items()):
        v = run.check_vectors
        length = np.hypot(v[:, 2], v[:, 3])
        q = ax.quiver(v[:, 0], v[:, 1], v[:, 2] * factor, v[:, 3] * factor, angles="xy", scale_units="xy", scale=1,
                      width=0.005, color=colours[model])
        ax.quiverkey(q, 0.72, 0.05, key_px * factor, f"{key_px:g} px", labelpos="E", coordinates="axes",
                     fontproperties={"size": 8})
        ax.plot(v[:, 0], v[:, 1], ".", markersize=2, color="0.4")
        ax.set_title(f"{model}, {run.control_count} control points\n90% of the errors below "
                     f"{np.percentile(length, 90):.3g} px", fontsize=9, loc="left")
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlim(low[0] - pad, high[0] + pad)
        ax.set_ylim(high[1] + pad, low[1] - pad)  # row down
        ax.set_xlabel("col (px)")
    axes[0][0].set_ylabel("row (px)")
    left_out = [m for m in comparison.models if m not in runs]
    title = (f"{comparison.project_name}: errors at the check points (predicted - measured), "
             f"vectors x {factor:.3g} on every panel")
    if left_out:
        title += f"\nnot shown (not evaluated or unusable, see compare.txt): {', '.join(left_out)}"
    fig.suptitle(title)
    return fig


def _rendered(fig) -> bytes:
    return png_bytes(fig, dpi=110, tight=True)


def figure_files(comparison: Comparison) -> dict:
    """``{"rmse_vs_control.png": bytes, "residual_vectors.png": bytes}`` (the second only when a
    model has check observations to draw)."""
    files = {"rmse_vs_control.png": _rendered(build_rmse_figure(comparison))}
    vectors = build_residual_figure(comparison)
    if vectors is not None:
        files["residual_vectors.png"] = _rendered(vectors)
    return files
