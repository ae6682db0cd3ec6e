"""``report.html``: the report of any block as one self-contained page (docs/project-format.md).

The page holds the summary and the tables of report.json's statistics (:mod:`.statistics_report`:
sigma0 and its global test, the observation groups, the control and check listings, the largest
w-tests, data snooping), the figures, and report.txt in full.  It is self-contained: CSS inline,
figures as base64 PNG ``data:`` URIs, no script and no external reference, so it opens from a
disk or a mail attachment alike.

Figures (:mod:`.report_figures`, matplotlib, the ``plots`` extra, of the data
:mod:`.report_data` gathers; without it the page says that
it has none): the image residuals of the block in plan (a mosaic: every residual at its ground
point) and per image (every image for small blocks, the worst by RMS for large ones), the
posterior precision of the points (planimetry and height), the control and check differences as
vectors and coloured heights, the estimated trajectory corrections of line-scanner strips over
time with their sigma bands, and the variance components of the observation groups.  A large
block is subsampled to :data:`.report_figures.MAX_VECTORS` vectors per figure; the captions say
how many are drawn.
"""

from __future__ import annotations

import base64
import html

import numpy as np

from . import report_figures as figures
from .report_data import frame_tiles, image_observations, projection_centres
from .statistics_report import AXES, observation_text, unit_spec

__all__ = ["report_html", "ALL_PANELS_UP_TO", "WORST_PANELS", "MAX_LISTED_POINTS"]

#: Blocks with at most this many images get one residual panel per image; larger ones the worst ...
ALL_PANELS_UP_TO = 9
#: ... this many images by RMS residual, beside the mosaic.
WORST_PANELS = 6
#: The mosaic draws residual vectors in its tiles only when each tile gets about this many.
MOSAIC_VECTORS_PER_TILE = 20
#: Rows of a control or check listing shown on the page (all of them are in report.json).
MAX_LISTED_POINTS = 200

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 1.5em auto;
       max-width: 1100px; padding: 0 1em; color: #222; line-height: 1.35; }
h1 { font-size: 1.45em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 1.6em;
     border-bottom: 1px solid #ccc; padding-bottom: 0.15em; }
table { border-collapse: collapse; margin: 0.5em 0 1em 0; font-size: 0.86em; }
th, td { padding: 0.18em 0.6em; border-bottom: 1px solid #e4e4e4; text-align: right; }
th { background: #f2f2f2; } td.t, th.t { text-align: left; }
.note { color: #555; font-size: 0.88em; } .bad { color: #b00; font-weight: 600; } .ok { color: #060; }
figure { margin: 1em 0; } figcaption { font-size: 0.86em; color: #444; max-width: 60em; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; }
pre { font-size: 0.78em; background: #fafafa; border: 1px solid #e4e4e4; padding: 0.6em; overflow-x: auto; }
.definition { font-family: ui-monospace, Menlo, Consolas, monospace; font-size: 0.9em; }
"""


def _e(value) -> str:
    return html.escape(str(value), quote=True)


def _num(value, spec: str = ".4f") -> str:
    if value is None:
        return "n/a"
    value = float(value)
    return format(value, spec) if np.isfinite(value) else "n/a"


def _table(header: list, rows: list, text_columns: int = 1) -> str:
    cells = "".join(f'<th class="t">{_e(h)}</th>' if k < text_columns else f"<th>{_e(h)}</th>"
                    for k, h in enumerate(header))
    body = []
    for row in rows:
        body.append("<tr>" + "".join(f'<td class="t">{_e(c)}</td>' if k < text_columns else f"<td>{_e(c)}</td>"
                                     for k, c in enumerate(row)) + "</tr>")
    return f"<table><thead><tr>{cells}</tr></thead><tbody>{''.join(body)}</tbody></table>\n"


def _img(png: bytes, alt: str, caption: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return (f'<figure><img src="data:image/png;base64,{data}" alt="{_e(alt)}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>\n")


def _residual_figures(result, obs) -> str:
    ok = obs["active"] & np.all(np.isfinite(obs["v"]), axis=1)
    okr = np.flatnonzero(ok)
    if len(okr) == 0:
        return "<p class=\"note\">No image observations.</p>\n"
    tiles = frame_tiles(result, obs, okr)
    n_images = len(obs["names"])
    code = obs["code"][okr]
    count = np.bincount(code, minlength=n_images)
    rms = np.sqrt(np.bincount(code, weights=np.sum(obs["v"][okr] ** 2, axis=1), minlength=n_images)
                  / np.maximum(2 * count, 1))
    if tiles is not None:
        frame = np.flatnonzero(obs["eo_row"] >= 0)
        tile_rms = np.where(count[frame] > 0, rms[frame], np.nan)
        # vectors only where a tile gets enough of them to show a pattern (MOSAIC_VECTORS_PER_TILE)
        pick = (okr[figures.subsample(len(okr), 2 * figures.MAX_VECTORS)]
                if 2 * figures.MAX_VECTORS >= MOSAIC_VECTORS_PER_TILE * len(frame) else okr[:0])
        tiles = {**frame_tiles(result, obs, pick if len(pick) else okr[:1]), "rms": tile_rms}
        if not len(pick):
            tiles["image"], tiles["col_row"] = tiles["image"][:0], tiles["col_row"][:0]
        png = figures.residual_mosaic_png(None, obs["v"][pick], None, len(pick), len(okr), tiles)
        caption = ("The block in plan (computation frame, m): each frame image as a tile at its projection centre, "
                   "coloured by the RMS of its image residuals (the tiles are shrunk so that neighbours do not "
                   "overlap)"
                   + (", with its residual vectors (px, col to the right, -v_row upwards) at their measured position "
                      "in the image's own axes: systematic patterns (a rotation, a scale, one strip apart) show as "
                      f"aligned vectors. {len(pick):,} of {len(okr):,} residuals drawn"
                      + (" (an even random subsample)." if len(pick) < len(okr) else ".")
                      if len(pick) else
                      f". With {len(frame):,} images the tiles are too small for vectors: the panels below show "
                      "those of the worst images."))
    else:
        placed = okr[obs["point_row"][okr] >= 0]
        placed = placed[np.all(np.isfinite(result.points_xyz[obs["point_row"][placed]]), axis=1)]
        pick = placed[figures.subsample(len(placed))]
        xyz = result.points_xyz[obs["point_row"][pick]]
        png = figures.residual_mosaic_png(xyz[:, :2], obs["v"][pick], projection_centres(result), len(pick),
                                          len(placed))
        caption = ("The block in plan (computation frame, m): each image residual (px; v_col to the right, v_row "
                   "drawn upwards as -v_row, since rows run down the image) at the adjusted position of its point, "
                   "with the projection centres or trajectories. Systematic patterns show as aligned vectors. "
                   f"{len(pick):,} of {len(placed):,} residuals drawn"
                   + (" (an even random subsample)." if len(pick) < len(placed) else "."))
    out = [_img(png, "image residuals of the block in plan", caption)]
    seen = np.flatnonzero(count > 0)
    if len(seen) <= ALL_PANELS_UP_TO:
        chosen, what = seen, "every image"
    else:
        chosen = seen[np.argsort(-rms[seen], kind="stable")[:WORST_PANELS]]
        what = f"the {WORST_PANELS} of {len(seen):,} images with the largest RMS residual"
    order = np.argsort(code, kind="stable")
    bounds = np.searchsorted(code[order], np.arange(n_images + 1))
    panels = []
    for k in chosen:
        rows = okr[order[bounds[k]:bounds[k + 1]]]
        rows = rows[figures.subsample(len(rows), 1000)]
        image_size = obs["size"][k]
        panels.append({"title": f"{obs['names'][k]}\nRMS {rms[k]:.2f} px, {count[k]} points", "col": obs["col"][rows],
                       "row": obs["row"][rows], "v": obs["v"][rows],
                       "size": None if not np.all(np.isfinite(image_size)) else tuple(int(x) for x in image_size)})
    out.append(_img(figures.image_panels_png(panels), "image residual vectors per image",
                    f"Residual vectors in the image (px; col to the right, row down), {what}; the key arrow gives "
                    "the scale of each panel. Frame images show their full format; line and satellite images the "
                    "extent of their measured points."))
    return "".join(out)


def _precision_figure(result) -> str:
    sigma = np.asarray(result.points_sigma, dtype=float)
    xyz = np.asarray(result.points_xyz, dtype=float)
    roles = np.asarray(result.bundle.point_role, dtype=str)
    ok = np.all(np.isfinite(xyz), axis=1) & np.all(np.isfinite(sigma), axis=1)
    if not ok.any():
        return "<p class=\"note\">No posterior sigmas (covariances were not computed).</p>\n"
    sel = np.flatnonzero(ok)
    keep = sel[figures.subsample(len(sel), 8000)]
    # control and check points are always drawn
    keep = np.union1d(keep, sel[roles[sel] != "tie"])
    png = figures.precision_map_png(xyz[keep, :2], np.hypot(sigma[keep, 0], sigma[keep, 1]), sigma[keep, 2],
                                    roles[keep], len(keep), len(sel))
    return _img(png, "posterior precision of the points",
                "Posterior standard deviations of the adjusted points (s0² Q, m): planimetric sqrt(sX² + sY²) left, "
                "height sZ right; red triangles control points, blue squares check points. Fixed coordinates have "
                "sigma 0.")


def _ground_figure(result) -> str:
    listings = []
    for listing in (result.control_points, result.check_points):
        if listing is not None and len(listing):
            listings.append({"role": listing.role, "xy": listing.given[:, :2], "d": listing.difference})
    if not listings:
        return ""
    return _img(figures.ground_residuals_png(listings), "control and check point differences",
                "Adjusted - given coordinates at the control points (red) and adjusted - withheld at the check "
                "points (blue), in plan: dX, dY as vectors (the key arrow gives the scale), dZ as colours.")


def _trajectory_figure(result) -> str:
    trajectories = getattr(result, "trajectories", None)
    if not trajectories:
        return ""
    strips = []
    given = {s.id: s for s in result.bundle.block.strips}
    for traj in trajectories[:8]:
        strip = given[traj["strip"]]
        d = np.empty((len(traj["times"]), 6))
        d[:, :3] = traj["position"] - strip.positions_m
        da = traj["opk_rad"] - strip.opk_rad
        d[:, 3:] = np.degrees(np.arctan2(np.sin(da), np.cos(da)))
        sigma = np.asarray(traj["sigma"], dtype=float).copy()
        sigma[:, 3:] = np.degrees(sigma[:, 3:])
        pick = figures.subsample(len(d), 2000)
        strips.append({"strip": traj["strip"], "t": np.asarray(traj["times"])[pick], "d": d[pick],
                       "sigma": sigma[pick]})
    more = len(trajectories) - len(strips)
    return _img(figures.trajectory_corrections_png(strips), "trajectory corrections over time",
                "The estimated correction of each strip's trajectory: adjusted minus given GNSS/IMU samples, "
                "positions (m) and attitudes omega, phi, kappa (deg), over the strip's time; the bands are +- 1 "
                "posterior sigma of the adjusted trajectory." + (f" {more} more strips in trajectory.csv." if more else ""))


def _variance_figure(report) -> str:
    groups = report.get("groups") or []
    if not groups:
        return ""
    labels = [g["label"] for g in groups]
    components = np.array([np.nan if g["variance_component"] is None else g["variance_component"] for g in groups])
    factors = None
    if report.get("variance_components") is not None:
        factors = np.array([g.get("variance_factor") or 1.0 for g in groups])
    return _img(figures.variance_components_png(labels, components, factors), "variance components",
                "Variance component s² = v'Pv_k / r_k of every observation group at the final weights (1: the "
                "group's residuals fit its given sigmas; 4: its sigmas are about twice too small)"
                + ("; orange: the factor variance component estimation applied to the given variances." if
                   factors is not None else "."))


def _statistics_tables(report: dict) -> str:
    out = []
    definition = report.get("sigma0_definition")
    if definition is not None:
        test = definition["global_test"]
        verdict = ("" if test["passed"] is None else
                   '<span class="ok">passed</span>' if test["passed"] else '<span class="bad">failed</span>')
        out.append(f'<p class="definition">{_e(definition["text"].split("; global test")[0])}</p>')
        if test["passed"] is not None:
            out.append(f"<p>Global test: v'Pv / sigma0² = {_num(test['statistic'], '.1f')} against chi²({test['redundancy']}),"
                       f" accepted within [{_num(test['lower'], '.1f')}, {_num(test['upper'], '.1f')}] at "
                       f"{100 * test['alpha']:g} % (p = {_num(test['p_value'], '.3f')}): {verdict}.</p>")
    groups = report.get("groups") or []
    if groups:
        estimated = report.get("variance_components") is not None
        out.append("<h2>Observation groups</h2>")
        header = ["group", "n", "redundancy r", "r / n", "RMS v/sigma", "variance component s²"]
        if estimated:
            header.append("estimated factor")
        rows = []
        for g in groups:
            row = [g["label"], g["count"], _num(g["redundancy"], ".1f"), _num(g["redundancy_share"], ".3f"),
                   _num(g["rms_normalized"], ".3f"), _num(g["variance_component"], ".3f")]
            if estimated:
                not_estimated = not report["variance_components"]["estimated"].get(g["label"], True)
                row.append(_num(g.get("variance_factor"), ".3f") + (" (too little redundancy: not estimated)"
                                                                   if not_estimated else ""))
            rows.append(row)
        out.append(_table(header, rows))
    for key, title, note in (
            ("control_points", "Control points", "adjusted - given (m), the point's posterior sigma (m), and Baarda's "
                                                 "w of each coordinate observation"),
            ("check_points", "Check points", "adjusted - withheld (m) and the point's posterior sigma (m)")):
        rows = report.get(key) or []
        if not rows:
            continue
        out.append(f"<h2>{title}</h2><p class=\"note\">{_e(note)}; \"fixed\" for a coordinate held fixed.</p>")
        control = key == "control_points" and "w" in rows[0]
        header = ["point", "dX", "dY", "dZ", "sigma X", "sigma Y", "sigma Z"] + (["w X", "w Y", "w Z"] if control else [])
        body = []
        for row in rows[:MAX_LISTED_POINTS]:
            cells = [row["point"]] + [_num(row["difference_m"][a]) for a in AXES]
            cells += ["fixed" if a in row["fixed"] else _num(row["sigma_m"][a]) for a in AXES]
            if control:
                cells += ["" if row["w"][a] is None else _num(row["w"][a], ".2f") for a in AXES]
            body.append(cells)
        out.append(_table(header, body))
        if len(rows) > MAX_LISTED_POINTS:
            out.append(f"<p class=\"note\">{MAX_LISTED_POINTS} of {len(rows)} listed; all in report.json "
                       f"({key}).</p>")
    largest = report.get("largest_w") or []
    if largest:
        out.append("<h2>Largest w-tests per group</h2><p class=\"note\">|w| &gt; 3.29 flags a blunder (alpha0 = 0.1 %);"
                   " MDB: the minimal detectable blunder (delta0 = 4.13, power 80 %); r: the redundancy number; image "
                   "coordinates of frame and line images in micrometres of the focal plane.</p>")
        for group in largest:
            out.append(f"<h3 style=\"font-size:1em\">{_e(group['group'])} ({group['tested']:,} tested components)</h3>")
            rows = [[observation_text(item["observation"]), item["component"], _num(item["residual"], unit_spec(item["unit"])),
                     _num(item["w"], ".2f"), _num(item["redundancy_number"], ".3f"),
                     _num(item["mdb"], unit_spec(item["unit"])),
                     item["unit"]] for item in group["largest"]]
            out.append(_table(["observation", "component", "v", "w", "r", "MDB", "unit"], rows, 2) if rows else
                       "<p class=\"note\">none tested (no redundancy)</p>")
    snooping = report.get("data_snooping")
    if snooping is not None:
        out.append("<h2>Data snooping</h2>")
        if snooping["run"]:
            out.append(f"<p>Run with the critical value {snooping['critical_value']:g}: "
                       f"{len(report['blunders'])} observation(s) removed.</p>")
        else:
            out.append("<p>Not run ([adjustment] snooping = false).</p>")
        if report["blunders"]:
            out.append(_table(["point", "image", "w"], [[b["point"], b["image"], _num(b["w"], ".2f")]
                                                        for b in report["blunders"]], 2))
    return "\n".join(out)


def _summary(report: dict) -> str:
    c = report["counts"]
    rows = [["converged", f"{report['converged']} after {report['iterations']} iterations, {report['seconds']} s"],
            ["sigma0 a posteriori", _num(report["sigma0"])], ["redundancy", report["redundancy"]],
            ["images", c["images"]], ["points", c["points"]], ["image observations", c["image_observations"]],
            ["control / check points", f"{c['control_points']} / {c['check_points']}"],
            ["image residuals", f"RMSE {_num(report['image_residuals']['rmse_px'])} px, max "
                                f"{_num(report['image_residuals']['max_px'])} px"]]
    out = [_table(["", ""], rows, 2)]
    table = []
    for name in ("control", "check"):
        t = report[name]
        if t is not None:
            table.append([name] + [_num(t["rmse"][a]) for a in AXES] + [_num(t["max_abs"][a]) for a in AXES])
    if table:
        out.append("<h2>Differences at ground points (m)</h2>")
        out.append(_table(["", "RMSE X", "RMSE Y", "RMSE Z", "max |d| X", "max |d| Y", "max |d| Z"], table))
    return "".join(out)


def report_html(result, report: dict, text: str, title: str) -> str:
    """The page (module docstring) of a block ``result`` with its report.json dict and report.txt text."""
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
             f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
             f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>Block adjustment: {_e(title)}</h1>", _summary(report), _statistics_tables(report)]
    if figures.figures_available():
        obs = image_observations(result)
        parts += ["<h2>Image residuals</h2>", _residual_figures(result, obs), "<h2>Precision of the points</h2>",
                  _precision_figure(result)]
        ground = _ground_figure(result)
        if ground:
            parts += ["<h2>Control and check points</h2>", ground]
        trajectory = _trajectory_figure(result)
        if trajectory:
            parts += ["<h2>Trajectory corrections</h2>", trajectory]
        parts += ["<h2>Variance components</h2>", _variance_figure(report)]
    else:
        parts.append("<h2>Figures</h2><p class=\"bad\">No figures: matplotlib is not installed (install the "
                     "<code>plots</code> extra: <code>pip install 'pushbroom-orientation[plots]'</code>).</p>")
    parts.append(f"<h2>report.txt</h2><details><summary>The full text report</summary><pre>{_e(text)}</pre></details>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
