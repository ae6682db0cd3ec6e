"""The figures of report.html, drawn with matplotlib (the ``plots`` extra) as PNG bytes.

Each function takes plain arrays (no result object) and returns the PNG of one figure; the page
(:mod:`.html_report`) embeds them.  Figures are drawn on matplotlib's Agg canvas directly (no
pyplot, so no global state and no display), small (about 100 dpi), and with at most
:data:`MAX_VECTORS` vectors per figure: a large block is subsampled, and the caption says so.
"""

from __future__ import annotations

import numpy as np

from ..figure_canvas import figures_available, new_figure, png_bytes

__all__ = ["figures_available", "MAX_VECTORS", "residual_mosaic_png", "image_panels_png", "precision_map_png",
           "ground_residuals_png", "trajectory_corrections_png", "variance_components_png", "subsample"]

#: The most vectors (or points) one figure draws; more are subsampled evenly.
MAX_VECTORS = 4000

_DPI = 100


def subsample(n: int, limit: int = MAX_VECTORS, seed: int = 0) -> np.ndarray:
    """Indices of at most ``limit`` of n items, a reproducible random draw in ascending order (all when n <= limit)."""
    if n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


def _figure(width_in: float, height_in: float, left=0.8, right=0.25, bottom=0.6, top=0.55, wspace=0.3, hspace=0.5):
    """A figure with fixed margins (inches; ``wspace``, ``hspace`` fractions of the axes): a
    layout engine would cost more than all the drawing of a large block."""
    figure = new_figure(width_in, height_in, dpi=_DPI)
    figure.subplots_adjust(left=left / width_in, right=1 - right / width_in, bottom=bottom / height_in,
                           top=1 - top / height_in, wspace=wspace, hspace=hspace)
    return figure


def _png(figure) -> bytes:
    return png_bytes(figure, dpi=_DPI)


def _vector_scale(u: np.ndarray, v: np.ndarray, extent: float, fraction: float = 0.06) -> float:
    """Drawing scale (plot units per vector unit) so that the 95th percentile vector is ``fraction`` of the extent."""
    length = np.hypot(u, v)
    length = length[np.isfinite(length)]
    typical = float(np.percentile(length, 95)) if len(length) else 0.0
    return fraction * extent / typical if typical > 0 else 1.0


def _key_length(scale: float, extent: float, fraction: float = 0.08) -> float:
    """A round key length (1, 2 or 5 times a power of ten) drawn about ``fraction`` of the extent long."""
    target = fraction * extent / scale
    if not np.isfinite(target) or target <= 0:
        return 1.0
    power = 10.0 ** np.floor(np.log10(target))
    return float(min((1.0, 2.0, 5.0, 10.0), key=lambda m: abs(m * power - target)) * power)


def _quiver(axes, x, y, u, v, scale, key, key_label, color="k", key_position=(0.82, 1.02), width=0.0022, **kwargs):
    """Vectors (u, v) at (x, y) drawn ``scale`` plot units per unit, with a key arrow of ``key`` units."""
    q = axes.quiver(x, y, u * scale, v * scale, angles="xy", scale_units="xy", scale=1.0, color=color, width=width,
                    headwidth=3.0, headlength=3.5, headaxislength=3.0, **kwargs)
    axes.quiverkey(q, key_position[0], key_position[1], key * scale, key_label, labelpos="E", coordinates="axes",
                   fontproperties={"size": 8})
    return q


def residual_mosaic_png(ground_xy: np.ndarray, v_px: np.ndarray, centres_xy: np.ndarray | None, drawn: int,
                        total: int, tiles: dict | None = None) -> bytes:
    """The block in plan with its image residuals (v_col, -v_row: row runs down the image).

    Without ``tiles``: every residual drawn at its point's adjusted ground position (``ground_xy``),
    with the projection centres.  With ``tiles`` (frame images): each image as a tile at its
    projection centre, in its own axes (col to the right, row down), its residuals at their
    (col, row) within it: ``tiles`` holds ``centre`` (k, 2) m, ``half`` (k, 2) m (half the tile's
    width and height), ``size`` (k, 2) px, ``image`` (n,) the tile of each residual, ``col_row`` (n, 2).
    ``drawn`` of ``total`` residuals are given.
    """
    figure = _figure(8.0, 6.4, top=0.6, right=0.2)
    axes = figure.add_subplot()
    if tiles is not None:
        from matplotlib.collections import PolyCollection

        c, h = tiles["centre"], tiles["half"]
        corners = np.stack([c + h * np.array(s) for s in ((-1, -1), (1, -1), (1, 1), (-1, 1))], axis=1)
        rms = np.asarray(tiles["rms"], dtype=float)
        shown = np.isfinite(rms)
        cells = PolyCollection(corners[shown], array=rms[shown], cmap="YlOrRd", edgecolors="0.55",
                               linewidths=0.3 if len(c) > 200 else 0.6, alpha=0.75)
        if shown.any():
            cells.set_clim(float(np.min(rms[shown])), float(np.max(rms[shown])))
        axes.add_collection(cells)
        bar = figure.colorbar(cells, ax=axes, shrink=0.8, pad=0.02)
        bar.set_label("RMS image residual of the image (px)", fontsize=8)
        k = tiles["image"]
        relative = tiles["col_row"] / tiles["size"][k] - 0.5          # -0.5 .. 0.5 over the image
        x = c[k, 0] + 2 * h[k, 0] * relative[:, 0]
        y = c[k, 1] - 2 * h[k, 1] * relative[:, 1]                     # row down
        extent = float(np.max(2 * h))
        scale = _vector_scale(v_px[:, 0], v_px[:, 1], extent, 0.1)
        low, high = (c - h).min(axis=0), (c + h).max(axis=0)
        axes.set_xlim(low[0] - 0.02 * np.ptp([low[0], high[0]]), high[0] + 0.02 * np.ptp([low[0], high[0]]))
        axes.set_ylim(low[1] - 0.02 * np.ptp([low[1], high[1]]), high[1] + 0.02 * np.ptp([low[1], high[1]]))
        title = (f"Each image a tile at its projection centre, coloured by its RMS residual; {drawn:,} of {total:,} "
                 "residual vectors drawn")
    else:
        x, y = ground_xy[:, 0], ground_xy[:, 1]
        if centres_xy is not None and len(centres_xy):
            axes.plot(centres_xy[:, 0], centres_xy[:, 1], ".", color="0.6", markersize=3, label="projection centres")
            axes.legend(loc="lower right", fontsize=8)
        extent = float(np.ptp(ground_xy, axis=0).max()) if len(ground_xy) else 1.0
        scale = _vector_scale(v_px[:, 0], v_px[:, 1], extent, 0.03)
        title = f"Image residuals at their ground points ({drawn:,} of {total:,} drawn)"
    if len(v_px):
        key = _key_length(scale, extent, 0.1 if tiles is not None else 0.08)
        _quiver(axes, x, y, v_px[:, 0], -v_px[:, 1], scale, key, f"{key:g} px image residual",
                color="k" if tiles is not None else "C3", key_position=(0.68, 1.02), width=0.0016)
    axes.set_xlabel("X (m)")
    axes.set_ylabel("Y (m)")
    axes.set_aspect("equal", adjustable="box" if tiles is not None else "datalim")
    axes.ticklabel_format(useOffset=False, style="plain")
    figure.suptitle(title, fontsize=9, x=0.02, y=0.985, ha="left")
    return _png(figure)


def image_panels_png(panels: list, columns: int = 3) -> bytes:
    """One panel per image: its residual vectors at their (col, row), row down.

    ``panels``: dicts ``title``, ``col``, ``row``, ``v`` (n, 2) px, ``size`` (width, height) px or None.
    """
    rows = int(np.ceil(len(panels) / columns))
    figure = _figure(3.2 * columns, 2.9 * rows + 0.3, left=0.7, right=0.2, bottom=0.55, top=0.75, wspace=0.45,
                     hspace=0.85)
    scale_all = []
    for p in panels:
        width, height = p["size"] if p["size"] is not None else (np.ptp(p["col"]) + 1, np.ptp(p["row"]) + 1)
        p["extent"] = float(max(width, height))
        scale_all.append(_vector_scale(p["v"][:, 0], p["v"][:, 1], p["extent"], 0.09))
    for k, p in enumerate(panels):
        axes = figure.add_subplot(rows, columns, k + 1)
        scale = scale_all[k]
        key = _key_length(scale, p["extent"], 0.12)
        _quiver(axes, p["col"], p["row"], p["v"][:, 0], -p["v"][:, 1], scale, key, f"{key:g} px", color="C3",
                key_position=(0.62, 1.13), width=0.006)
        if p["size"] is not None:
            width, height = p["size"]
            axes.set_xlim(-0.5, width - 0.5)
            axes.set_ylim(height - 0.5, -0.5)
        else:
            axes.invert_yaxis()
        axes.set_aspect("equal", adjustable="box")
        axes.set_title(p["title"], fontsize=8, loc="left")
        axes.tick_params(labelsize=7)
        axes.set_xlabel("col (px)", fontsize=7)
        axes.set_ylabel("row (px)", fontsize=7)
    return _png(figure)


def precision_map_png(xy: np.ndarray, sigma_xy: np.ndarray, sigma_z: np.ndarray, roles: np.ndarray, drawn: int,
                      total: int) -> bytes:
    """Two maps of the adjusted points coloured by their posterior sigma: planimetric
    sqrt(sX^2 + sY^2) and height sZ (m); control points as triangles, check points as squares."""
    figure = _figure(10.0, 4.6, left=0.7, right=0.1, top=0.75, wspace=0.25)
    for k, (values, label) in enumerate(((sigma_xy, "sigma XY = sqrt(sX² + sY²) (m)"), (sigma_z, "sigma Z (m)"))):
        axes = figure.add_subplot(1, 2, k + 1)
        finite = np.isfinite(values)
        lo, hi = (np.nanpercentile(values[finite], [1, 99]) if finite.any() else (0.0, 1.0))
        size = float(np.clip(4000.0 / max(int(finite.sum()), 1), 3.0, 30.0))
        points = axes.scatter(xy[finite, 0], xy[finite, 1], c=values[finite], s=size, cmap="viridis",
                              vmin=float(lo), vmax=float(hi) if hi > lo else None, linewidths=0)
        for role, marker in (("control", "^"), ("check", "s")):
            sel = roles == role
            if sel.any():
                axes.scatter(xy[sel, 0], xy[sel, 1], marker=marker, s=36, facecolors="none", edgecolors="r" if
                             role == "control" else "b", linewidths=1.0, label=f"{role} points")
        bar = figure.colorbar(points, ax=axes, shrink=0.85)
        bar.set_label(label, fontsize=8)
        axes.set_aspect("equal", adjustable="datalim")
        axes.ticklabel_format(useOffset=False, style="plain")
        axes.set_xlabel("X (m)")
        axes.set_ylabel("Y (m)")
        axes.tick_params(labelsize=7)
        axes.set_title(("Planimetric" if k == 0 else "Height") + " precision", fontsize=10, loc="left")
        if k == 0 and (roles != "tie").any():
            axes.legend(loc="lower right", fontsize=7)
    figure.suptitle(f"Posterior sigmas of the points ({drawn:,} of {total:,} drawn; colour scale from the 1st to the "
                    "99th percentile)", fontsize=9)
    return _png(figure)


def ground_residuals_png(listings: list) -> bytes:
    """Control and check points in plan: adjusted - given as vectors (dX, dY) with a key, and dZ as
    coloured markers (diverging scale, symmetric about 0).

    ``listings``: dicts ``role``, ``xy`` (n, 2), ``d`` (n, 3) m.
    """
    figure = _figure(10.0, 4.6, left=0.7, right=0.1, top=0.5, wspace=0.25)
    all_xy = np.vstack([item["xy"] for item in listings])
    all_d = np.vstack([item["d"] for item in listings])
    extent = float(np.ptp(all_xy, axis=0).max()) or 1.0
    axes = figure.add_subplot(1, 2, 1)
    scale = _vector_scale(all_d[:, 0], all_d[:, 1], extent, 0.08)
    key = _key_length(scale, extent)
    colors = {"control": "r", "check": "b"}
    for k, item in enumerate(listings):
        axes.plot(item["xy"][:, 0], item["xy"][:, 1], "^" if item["role"] == "control" else "s",
                  color=colors[item["role"]], markersize=5, fillstyle="none", label=f"{item['role']} points")
        q = axes.quiver(item["xy"][:, 0], item["xy"][:, 1], item["d"][:, 0] * scale, item["d"][:, 1] * scale,
                        angles="xy", scale_units="xy", scale=1.0, color=colors[item["role"]], width=0.004)
    axes.quiverkey(q, 0.75, 1.03, key * scale, f"{key:g} m", labelpos="E", coordinates="axes",
                   fontproperties={"size": 8}, color="k")
    axes.set_title("dX, dY (adjusted - given)", fontsize=10, loc="left")
    axes.legend(loc="lower right", fontsize=7)
    second = figure.add_subplot(1, 2, 2)
    limit = float(np.nanmax(np.abs(all_d[:, 2]))) if len(all_d) else 1.0
    for item in listings:
        points = second.scatter(item["xy"][:, 0], item["xy"][:, 1], c=item["d"][:, 2], cmap="coolwarm",
                                vmin=-limit, vmax=limit, s=60, marker="^" if item["role"] == "control" else "s",
                                edgecolors="k", linewidths=0.5)
    bar = figure.colorbar(points, ax=second, shrink=0.85)
    bar.set_label("dZ (m)", fontsize=8)
    second.set_title("dZ (adjusted - given); triangles control, squares check", fontsize=10, loc="left")
    for a in (axes, second):
        a.set_aspect("equal", adjustable="datalim")
        a.ticklabel_format(useOffset=False, style="plain")
        a.set_xlabel("X (m)")
        a.set_ylabel("Y (m)")
        a.tick_params(labelsize=7)
    return _png(figure)


def trajectory_corrections_png(strips: list) -> bytes:
    """Per strip the estimated correction of the trajectory (adjusted - given samples) over time,
    positions (m) and attitudes (deg), each with its +- 1 sigma band.

    ``strips``: dicts ``strip``, ``t`` (n,) s, ``d`` (n, 6) m and deg, ``sigma`` (n, 6) m and deg.
    """
    figure = _figure(10.0, 2.3 * len(strips) + 0.4, left=0.7, right=0.2, bottom=0.55, top=0.45, wspace=0.2,
                     hspace=0.75)
    names = (("dX", "dY", "dZ"), ("domega", "dphi", "dkappa"))
    for s, strip in enumerate(strips):
        t = strip["t"] - strip["t"][0]
        for part in range(2):
            axes = figure.add_subplot(len(strips), 2, 2 * s + part + 1)
            for k in range(3):
                c = 3 * part + k
                line, = axes.plot(t, strip["d"][:, c], lw=1.2, label=names[part][k], color=f"C{k}")
                sigma = strip["sigma"][:, c]
                if np.isfinite(sigma).any():
                    axes.fill_between(t, strip["d"][:, c] - sigma, strip["d"][:, c] + sigma, color=line.get_color(),
                                      alpha=0.2, linewidth=0)
            axes.set_ylabel("m" if part == 0 else "deg", fontsize=8)
            axes.set_xlabel(f"time since {strip['t'][0]:.2f} s (s)", fontsize=8)
            axes.tick_params(labelsize=7)
            axes.set_title(f"strip {strip['strip']}: {'position' if part == 0 else 'attitude'}", fontsize=9, loc="left")
            axes.legend(fontsize=7, ncols=3, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False,
                        borderaxespad=0.1)
    return _png(figure)


def variance_components_png(labels: list, components: np.ndarray, factors: np.ndarray | None) -> bytes:
    """Bars of the variance component s_k^2 of every observation group (1: the given sigmas fit),
    and, when estimated, the factor variance component estimation applied to the given variances."""
    n = len(labels)
    height = 0.45 * n * (2 if factors is not None else 1) + 1.2 + (0.35 if factors is not None else 0.0)
    figure = _figure(7.5, height, left=0.3 + 0.065 * max(len(label) for label in labels), right=0.3,
                     bottom=0.6 + (0.35 if factors is not None else 0.0), top=0.4)
    axes = figure.add_subplot()
    y = np.arange(n)
    height = 0.4 if factors is not None else 0.6
    values = np.nan_to_num(np.asarray(components, dtype=float), nan=0.0)
    axes.barh(y - (height / 2 if factors is not None else 0), values, height=height, color="C0",
              label="variance component s² = v'Pv_k / r_k")
    if factors is not None:
        axes.barh(y + height / 2, np.asarray(factors, dtype=float), height=height, color="C1",
                  label="estimated factor of the given variances")
    for k, value in enumerate(components):
        axes.text(values[k], y[k] - (height / 2 if factors is not None else 0), f" {value:.3f}" if np.isfinite(value)
                  else " n/a (no redundancy)", va="center", fontsize=7)
    axes.axvline(1.0, color="k", lw=0.8, ls="--")
    axes.set_yticks(y, labels, fontsize=8)
    axes.invert_yaxis()
    axes.set_xlabel("variance ratio (1 = as given)")
    if factors is not None:
        axes.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.25), ncols=2)
    axes.set_title("Variance components s² = v'Pv_k / r_k of the observation groups", fontsize=10, loc="left")
    axes.set_xlim(0, max(1.2, 1.15 * float(np.nanmax(np.r_[values, factors if factors is not None else []]))))
    return _png(figure)
