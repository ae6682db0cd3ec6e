"""The statistics part of every report: one writer for frame, line-scanner, satellite/RPC and mixed blocks.

Everything here is read from the core's :class:`frame.adjustment.statistics.AdjustmentStatistics`
(``result.statistics``) and the block's control and check listings
(:class:`frame.point_results.PointDifferences`, ``result.control_points``, ``result.check_points``);
no model computes a statistic of its own (docs/statistics.md):

- the line that defines sigma0, sqrt(v'Pv / r), with the chi-square global test;
- the group table: per observation group the count, redundancy, redundancy share, RMS of the
  normalised residuals, variance component and, when variance components were estimated, the
  estimated factor;
- the per-point listing of control and check points: adjusted - given per axis with the point's
  posterior sigma ("fixed" for a fixed coordinate), and the w-test of each control coordinate;
- the largest w-tests of every group (:data:`LARGEST_W`) with residual, redundancy number and
  minimal detectable blunder;
- whether data snooping ran.

:func:`statistics_json` gives the extension keys of report.json, :func:`statistics_text` the
sections of report.txt; report.html (:mod:`.html_report`) renders the same dict.
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["statistics_json", "statistics_text", "snooping_text", "component_names", "LARGEST_W", "AXES",
           "sigma0_definition_text", "value_with_sigma"]

#: How many of the largest |w| of each observation group the reports list.
LARGEST_W = 10

AXES = ("x", "y", "z")

_POSE = (("X", "m", 1.0), ("Y", "m", 1.0), ("Z", "m", 1.0), ("omega", "deg", float(np.degrees(1.0))),
         ("phi", "deg", float(np.degrees(1.0))), ("kappa", "deg", float(np.degrees(1.0))))
#: Per residual group: (name, unit, factor from the adjustment's unit) of each residual component.
#: Image coordinates of frame and line images are residuals in the focal plane (mm, shown in
#: micrometres; x along track for line images); those of satellite images are pixels.
_COMPONENTS = {
    "image_points": (("x", "um", 1000.0), ("y", "um", 1000.0)),
    "linescan_image_points": (("x", "um", 1000.0), ("y", "um", 1000.0)),
    "rpc_image_points": (("col", "px", 1.0), ("row", "px", 1.0)),
    "satellite_image_points": (("col", "px", 1.0), ("row", "px", 1.0)),
    "eo_observations": _POSE,
    "trajectory_samples": _POSE,
    "fix_observations": _POSE,
    "fix_smoothness": _POSE,
    "control_points": (("X", "m", 1.0), ("Y", "m", 1.0), ("Z", "m", 1.0)),
    "interior_observations": (("f", "mm", 1.0), ("x0", "mm", 1.0), ("y0", "mm", 1.0)),
}


#: Format of residuals and minimal detectable blunders per unit in the tables: fixed decimals at
#: about 1/1000 of a typical sigma (0.01 um, 0.001 px, 0.1 mm, 1e-5 deg), significant digits else.
_UNIT_SPEC = {"um": ".2f", "px": ".3f", "m": ".4f", "mm": ".4f", "deg": ".5f"}


def unit_spec(unit: str) -> str:
    """The format of a residual or an MDB in ``unit`` in report.txt and report.html."""
    return _UNIT_SPEC.get(unit, ".4g")


def component_names(residual_group: str, m: int) -> tuple:
    """(name, unit, factor) of the m residual components of a group; ``c0``, ``c1`` ... in the
    adjustment's own units for groups without a name table."""
    known = _COMPONENTS.get(residual_group)
    if known is not None and len(known) == m:
        return known
    return tuple((f"c{k}", "", 1.0) for k in range(m))


def _number(value, digits: int = 6):
    value = float(value)
    return None if not np.isfinite(value) else round(value, digits)


def sigma0_definition_text(definition: dict) -> str:
    """``sigma0 a posteriori = sqrt(v'Pv / r) = 1.002 (a priori 1; r = 1234)`` and the global test."""
    s0 = definition["sigma0"]
    test = definition["global_test"]
    head = (f"sigma0 a posteriori = sqrt(v'Pv / r) = sqrt({_fmt(definition['weighted_square_sum'], '.4g')} / "
            f"{definition['redundancy']}) = {_fmt(s0, '.4f')} (a priori {definition['sigma0_apriori']:g}; "
            f"r = n - u = {definition['observations']} - {definition['unknowns']}"
            + (f" + {definition['datum_defect']}" if definition.get("datum_defect") else "") + ")")
    if test["passed"] is None:
        return head + "; global test: not possible without redundancy"
    verdict = "passed" if test["passed"] else "FAILED"
    return (head + f"; global test v'Pv / sigma0^2 ~ chi2({test['redundancy']}): {_fmt(test['statistic'], '.1f')} in "
            f"[{_fmt(test['lower'], '.1f')}, {_fmt(test['upper'], '.1f')}] at {100 * test['alpha']:g} %: {verdict}")


def _fmt(value, spec: str) -> str:
    return "n/a" if value is None or not np.isfinite(float(value)) else format(float(value), spec)


def statistics_json(result, alpha: float = 0.05) -> dict:
    """The extension keys of report.json (docs/project-format.md): ``sigma0_definition``,
    ``groups``, ``variance_components``, ``control_points``, ``check_points``, ``largest_w`` and
    ``data_snooping``; {} for a result without the core's statistics."""
    stats = getattr(result, "statistics", None)
    if stats is None:
        return {}
    test = stats.global_test(alpha)
    definition = {
        "sigma0": _number(stats.sigma0), "sigma0_apriori": float(stats.sigma0_apriori),
        "weighted_square_sum": _number(stats.weighted_square_sum), "redundancy": int(stats.redundancy),
        "observations": int(stats.observations), "unknowns": int(stats.unknowns),
        "datum_defect": int(stats.redundancy - stats.observations + stats.unknowns),
        "global_test": {"alpha": alpha, "statistic": _number(test["statistic"], 4),
                        "redundancy": int(test["redundancy"]),
                        "lower": None if test["lower"] is None else _number(test["lower"], 4),
                        "upper": None if test["upper"] is None else _number(test["upper"], 4),
                        "p_value": None if test["p_value"] is None else _number(test["p_value"], 6),
                        "passed": test["passed"]},
    }
    definition["text"] = sigma0_definition_text(definition)
    estimate = stats.variance_components
    groups = []
    for g in stats.groups:
        row = {"label": g.label, "residual_group": g.residual_group, "count": int(g.count),
               "redundancy": _number(g.redundancy, 3), "redundancy_share": _number(g.redundancy_share, 4),
               "rms_normalized": _number(g.rms_normalized, 4), "weighted_square_sum": _number(g.weighted_square_sum, 4),
               "variance_component": _number(g.variance_component, 4)}
        if estimate is not None:
            row["variance_factor"] = _number(g.variance_factor, 4)
            row["sigma_factor"] = _number(g.sigma_factor, 4)
        groups.append(row)
    return {
        "sigma0_definition": definition,
        "groups": groups,
        "variance_components": None if estimate is None else {
            "iterations": int(estimate.iterations), "converged": bool(estimate.converged),
            "factors": {label: _number(f, 4) for label, f in estimate.as_dict().items()},
            "estimated": {label: bool(e) for label, e in zip(estimate.labels, estimate.estimated)}},
        "control_points": _listing_json(getattr(result, "control_points", None)),
        "check_points": _listing_json(getattr(result, "check_points", None)),
        "largest_w": _largest_w(stats),
        "data_snooping": _snooping(result),
    }


def _snooping(result) -> dict:
    settings = getattr(result.bundle.block, "settings", None)
    critical = getattr(settings, "snooping_critical", 3.29)
    return {"run": bool(getattr(result, "snooping", False)), "critical_value": float(critical),
            "removed": len(getattr(result, "blunders", [])) if getattr(result, "snooping", False) else 0}


def _listing_json(listing) -> list:
    """Per point: ``point``, ``difference_m`` (adjusted - given), ``sigma_m`` (null where fixed or
    unknown), ``fixed`` (the axes held fixed) and, for control points, ``w``, ``mdb_m``, ``redundancy``."""
    if listing is None:
        return []
    out = []
    difference = listing.difference
    for k, point in enumerate(listing.ids):
        row = {"point": str(point),
               "difference_m": {a: _number(difference[k, i]) for i, a in enumerate(AXES)},
               "sigma_m": {a: None if listing.fixed[k, i] else _number(listing.sigma[k, i]) for i, a in enumerate(AXES)},
               "fixed": [a for i, a in enumerate(AXES) if listing.fixed[k, i]]}
        if listing.w is not None:
            row["w"] = {a: _number(listing.w[k, i], 3) for i, a in enumerate(AXES)}
            row["mdb_m"] = {a: _number(listing.mdb[k, i]) for i, a in enumerate(AXES)}
            row["redundancy"] = {a: _number(listing.redundancy[k, i], 4) for i, a in enumerate(AXES)}
        out.append(row)
    return out


def _observation_id(labels, row: int) -> dict:
    if isinstance(labels, dict):
        return {key: str(np.asarray(values)[row]) for key, values in labels.items()}
    if labels is not None and len(labels) > row:
        return {"id": str(labels[row])}
    return {"row": int(row)}


def observation_text(observation: dict) -> str:
    """How a table names an observation of ``largest_w``: its ids side by side (``point image``),
    or ``row N`` for a group whose observations have no ids (e.g. trajectory samples)."""
    if set(observation) == {"row"}:
        return f"row {observation['row']}"
    return " ".join(str(value) for value in observation.values())


def _largest_w(stats, count: int = LARGEST_W) -> list:
    """Per observation group: how many components were tested, and the ``count`` largest |w|."""
    if stats.tests is None:
        return []
    out = []
    for g in stats.groups:
        tests = stats.tests.get(g.residual_group)
        if tests is None:
            continue
        rows = np.asarray(g.rows, dtype=np.int64)
        comps = np.asarray(g.components, dtype=np.int64)
        w = tests.w[rows[:, None], comps[None, :]]
        magnitude = np.nan_to_num(np.abs(w), nan=-1.0)  # untested (nan) below every tested |w|
        tested = int(np.sum(np.isfinite(w)))
        flat = magnitude.ravel()
        k = min(count, tested)
        top = np.argpartition(-flat, k - 1)[:k] if k else np.zeros(0, dtype=np.int64)
        top = top[np.argsort(-flat[top], kind="stable")]
        names = component_names(g.residual_group, tests.w.shape[1])
        largest = []
        for cell in top:
            i, j = divmod(int(cell), len(comps))
            row, comp = int(rows[i]), int(comps[j])
            name, unit, factor = names[comp]
            effect = tests.point_effect
            largest.append({
                "observation": _observation_id(stats.labels[g.residual_group], row), "component": name, "unit": unit,
                "residual": _number(stats.residuals[g.residual_group][row, comp] * factor),
                "normalized_residual": _number(stats.normalized[g.residual_group][row, comp], 4),
                "redundancy_number": _number(tests.redundancy[row, comp], 4),
                "w": _number(tests.w[row, comp], 3),
                "mdb": _number(tests.mdb[row, comp] * factor),
                "external": _number(tests.external[row, comp], 3),
                "point_effect_m": None if effect is None else _number(effect[row, comp])})
        out.append({"group": g.label, "tested": tested, "largest": largest})
    return out


def snooping_text(report: dict) -> str:
    """Data snooping: "not run", or what it removed (report.txt); robust down-weighting when listed."""
    snooping = report.get("data_snooping") or {"run": bool(report["blunders"]), "critical_value": 3.29}
    blunders = report["blunders"]
    lines = [""]
    if snooping["run"]:
        lines.append(f"  Data snooping (|w| > {snooping['critical_value']:g}): {len(blunders)} observation(s) removed")
    else:
        lines.append("  Data snooping: not run ([adjustment] snooping = false)")
        if blunders:
            lines.append(f"  Robust estimation: {len(blunders)} observation(s) with a weight below 0.1")
    lines += [f"    point {item['point']} in image {item['image']}: w = {_fmt(item['w'], '.2f')}" for item in blunders]
    return "\n".join(lines) + "\n"


def value_with_sigma(value: float, sigma: float, free: bool, spec: str = ".5f") -> str:
    """``value +- sigma`` for an estimated value, ``value fixed`` for one held fixed (never ``+- 0``)."""
    if not free:
        return f"{format(value, spec)} fixed"
    return f"{format(value, spec)} +- {_fmt(sigma, spec.lstrip('+'))}"


def _cell(value, spec: str, width: int) -> str:
    """``value`` right-aligned in ``width`` characters, with at least one space before it (a
    number wider than its column shifts the row but never runs into its neighbour)."""
    return (" " + _fmt(value, spec)).rjust(width)


def statistics_text(report: dict) -> str:
    """The sections of report.txt from the keys of :func:`statistics_json` ('' without them)."""
    if "sigma0_definition" not in report:
        return ""
    out = io.StringIO()
    out.write("\n  " + report["sigma0_definition"]["text"].replace("; global test", "\n  global test") + "\n")
    estimated = report["variance_components"] is not None
    out.write("\n  Observation groups (redundancy share r/n; RMS of v/sigma; variance component s^2 = v'Pv_k / r_k"
              + ("; factor: estimated variance factor of the given sigmas^2" if estimated else "") + ")\n")
    width = max([len(g["label"]) for g in report["groups"]] + [20])
    out.write(f"  {'group':{width}s}{'n':>9s}{'r':>11s}{'r/n':>8s}{'RMS v/s':>9s}{'s^2':>9s}"
              + (f"{'factor':>9s}" if estimated else "") + "\n")
    for g in report["groups"]:
        out.write(f"  {g['label']:{width}s}{g['count']:9d}{_cell(g['redundancy'], '.1f', 11)}"
                  f"{_cell(g['redundancy_share'], '.3f', 8)}{_cell(g['rms_normalized'], '.3f', 9)}"
                  f"{_cell(g['variance_component'], '.3f', 9)}"
                  + (_cell(g.get('variance_factor'), '.3f', 9) if estimated else "") + "\n")
    if estimated:
        vc = report["variance_components"]
        out.write(f"  variance components estimated in {vc['iterations']} further adjustment(s), "
                  f"{'converged' if vc['converged'] else 'NOT converged'}; groups not estimated (too little "
                  f"redundancy): {', '.join(k for k, e in vc['estimated'].items() if not e) or 'none'}\n")
    for key, title in (("control_points", "Control points: adjusted - given (m), posterior sigma (m), w of the "
                                           "coordinate observation"),
                       ("check_points", "Check points: adjusted - withheld (m), posterior sigma (m)")):
        rows = report[key]
        if not rows:
            continue
        out.write(f"\n  {title}\n")
        control = key == "control_points"
        out.write(f"  {'point':12s}{'dX':>9s}{'dY':>9s}{'dZ':>9s}{'sX':>9s}{'sY':>9s}{'sZ':>9s}"
                  + (f"{'wX':>7s}{'wY':>7s}{'wZ':>7s}" if control else "") + "\n")
        for row in rows:
            sig = ["fixed".rjust(9) if a in row["fixed"] else _cell(row["sigma_m"][a], ".4f", 9) for a in AXES]
            line = f"  {row['point']:12s}" + "".join(_cell(row["difference_m"][a], ".4f", 9) for a in AXES) + "".join(sig)
            if control and "w" in row:
                line += "".join("".rjust(7) if row["w"][a] is None else _cell(row["w"][a], ".2f", 7) for a in AXES)
            out.write(line + "\n")
    if report["largest_w"]:
        out.write(f"\n  Largest w-tests per group (|w| > 3.29 flags a blunder at alpha0 = 0.1 %; MDB for delta0 = 4.13; "
                  "r the redundancy number; image coordinates in um of the focal plane)\n")
    for group in report["largest_w"]:
        out.write(f"  {group['group']} ({group['tested']} tested components)\n")
        if not group["largest"]:
            out.write("    none tested (no redundancy)\n")
            continue
        out.write(f"    {'observation':28s}{'comp':>6s}{'v':>11s}{'w':>8s}{'r':>7s}{'MDB':>11s}  unit\n")
        for item in group["largest"]:
            ident = observation_text(item["observation"])
            spec = unit_spec(item["unit"])
            out.write(f"    {ident[:28]:28s}{item['component']:>6s}{_cell(item['residual'], spec, 11)}"
                      f"{_cell(item['w'], '.2f', 8)}{_cell(item['redundancy_number'], '.4f', 7)}"
                      f"{_cell(item['mdb'], spec, 11)}  {item['unit']}\n")
    return out.getvalue()
