"""``pushbroom bal FILE``: solve a Bundle Adjustment in the Large problem with the core.

Prints the initial and final cost (1/2 the sum of squared reprojection residuals in px^2, as BAL
solvers report it), the iterations and the seconds split into Jacobian evaluation, normal
equations with the Schur complement, and the sparse linear solve.  ``total`` runs from the
arrays in memory to the solution: file parsing is excluded, building the problem and the
structure of the normal equations are included.
"""

from __future__ import annotations

import json
import sys
import time

__all__ = ["register", "solve_bal_file", "solve_bal"]

#: Relative decrease of the cost at which the solve stops (the usual BAL benchmark setting).
FUNCTION_TOLERANCE = 1e-6


def solve_bal_file(path, max_iterations: int = 50, linear_solver=None, statistics: bool = False) -> dict:
    """Read and solve a BAL file; returns the numbers the command prints.

    Returns
    -------
    dict
        ``initial_cost``, ``final_cost``, ``iterations``, ``converged``, ``message``,
        ``seconds`` {``total``, ``jacobian``, ``normal_equations``, ``linear_solve``} and
        ``cameras``/``points``/``observations`` (counts); with ``statistics`` also
        ``statistics`` (:func:`frame.bal.statistics.bal_statistics`, under a minimal datum) and
        ``seconds["statistics"]`` (not part of ``total``).
    """
    from frame.bal import read_bal

    return solve_bal(read_bal(path), max_iterations=max_iterations, linear_solver=linear_solver,
                     statistics=statistics)


def solve_bal(data, max_iterations: int = 50, linear_solver=None, statistics: bool = False) -> dict:
    """Solve a :class:`frame.bal.BalData` in memory; the same dict as :func:`solve_bal_file`
    plus ``cameras_solution`` (n, 9) and ``points_solution`` (n, 3) in BAL conventions."""
    from frame.adjustment.solver import SolverOptions, solve
    from frame.bal import bal_cameras, build_bal_problem

    started = time.perf_counter()
    bal = build_bal_problem(data)
    options = SolverOptions(
        max_iterations=max_iterations,
        function_tolerance=FUNCTION_TOLERANCE,
        check_rank=False,  # a free network: the damping regularises the similarity datum defect
        linear_solver=linear_solver,
    )
    summary = solve(bal.problem, options)
    total = time.perf_counter() - started
    extra = {}
    if statistics:
        from frame.bal.statistics import bal_statistics

        started = time.perf_counter()
        extra["statistics"] = bal_statistics(bal.problem, summary.weights, linear_solver)
        extra["statistics_s"] = time.perf_counter() - started
    return {
        "initial_cost": summary.initial_cost,
        "final_cost": summary.final_cost,
        "iterations": summary.iterations,
        "converged": summary.converged,
        "message": summary.message,
        "seconds": {
            "total": total,
            "jacobian": summary.seconds["jacobian"],
            "normal_equations": summary.seconds["normal_equations"],
            "linear_solve": summary.seconds["linear_solve"],
            **({"statistics": extra["statistics_s"]} if statistics else {}),
        },
        **({"statistics": extra["statistics"]} if statistics else {}),
        "cameras_solution": bal_cameras(bal.problem),
        "points_solution": bal.problem.parameter_sets["points"].values.copy(),
        "cameras": data.n_cameras,
        "points": data.n_points,
        "observations": data.n_observations,
    }


def command_bal(args) -> int:
    from pushbroom.cli import EXIT_NOT_CONVERGED, EXIT_OK, run_guarded

    def action():
        if args.max_iterations < 1:
            from frame.errors import InputError

            raise InputError(f"--max-iterations: expected an integer >= 1, found {args.max_iterations}")
        result = solve_bal_file(args.file, max_iterations=args.max_iterations, statistics=args.statistics)
        if args.json:
            keys = ("initial_cost", "final_cost", "iterations", "seconds")
            out = {k: result[k] for k in keys}
            if args.statistics:
                out["statistics"] = _statistics_json(result["statistics"])
            print(json.dumps(out))
        else:
            s = result["seconds"]
            print(
                f"BAL problem {args.file}: {result['cameras']} cameras, {result['points']} points, "
                f"{result['observations']} observations\n"
                f"initial cost  {result['initial_cost']:.6e}\n"
                f"final cost    {result['final_cost']:.6e}\n"
                f"iterations    {result['iterations']} ({result['message']})\n"
                f"seconds       total {s['total']:.3f} (Jacobian {s['jacobian']:.3f}, "
                f"normal equations/Schur {s['normal_equations']:.3f}, linear solve {s['linear_solve']:.3f})"
            )
            if args.statistics:
                st = _statistics_json(result["statistics"])
                print(f"sigma0        {st['sigma0']:.4f} px a posteriori (a priori 1 px), redundancy "
                      f"{st['redundancy']} (minimal datum: 7 coordinates held)\n"
                      f"redundancy numbers: mean {st['mean_redundancy_number']:.3f}; |w| > 3.29: "
                      f"{st['w_above_critical']} of {st['tested']} components; largest MDB {st['max_mdb_px']:.3f} px\n"
                      f"statistics    {s['statistics']:.3f} s")
        if not result["converged"]:
            print(f"pushbroom bal: {result['message']}", file=sys.stderr)
        return EXIT_OK if result["converged"] else EXIT_NOT_CONVERGED

    return run_guarded(action)


def _statistics_json(stats) -> dict:
    """The summary of the BAL statistics that the command prints (numbers of the one group)."""
    import numpy as np

    tests = stats.tests["bal_observations"]
    tested = np.isfinite(tests.w)
    return {"sigma0": stats.sigma0, "redundancy": stats.redundancy,
            "mean_redundancy_number": float(np.mean(tests.redundancy[tested])) if tested.any() else float("nan"),
            "w_above_critical": int(np.sum(np.abs(tests.w[tested]) > 3.29)), "tested": int(tested.sum()),
            "max_mdb_px": float(np.max(tests.mdb[tested])) if tested.any() else float("nan")}


def register(commands, simulate_kinds) -> None:
    """Add ``pushbroom bal FILE [--json] [--max-iterations N]``."""
    p = commands.add_parser("bal", help="solve a Bundle Adjustment in the Large problem file (.txt or .txt.bz2)")
    p.add_argument("file", help="BAL problem file, plain or bzip2-compressed")
    p.add_argument("--json", action="store_true", help="print one JSON line with costs, iterations and seconds")
    p.add_argument("--max-iterations", type=int, default=50, help="Levenberg-Marquardt iterations at most (default 50)")
    p.add_argument("--statistics", action="store_true",
                   help="also sigma0, redundancy numbers, w-tests and minimal detectable blunders (under a minimal datum)")
    p.set_defaults(func=command_bal)
