"""Levenberg-Marquardt over the reduced normal equations.

Minimises  F(x) = 1/2 sum_i p_i |(f_i(x) - l_i) / sigma_i|^2  over the free tangent coordinates
of every parameter set.  Each iteration linearises all residual groups in bulk, forms the reduced
normal equations (:mod:`frame.adjustment.normal_equations`), solves them by sparse Cholesky,
back-substitutes the points and applies the step through each set's manifold (attitudes by a
local rotation increment).  The damping follows Nielsen's rule: after a step with gain ratio
rho = (F(x) - F(x + dx)) / (L(0) - L(dx)) > 0 the damping is multiplied by
max(1/3, 1 - (2 rho - 1)^3), after a rejected step by nu (doubling nu): the trust-region radius
update of Levenberg-Marquardt with radius 1/damping.  A damped system whose factorisation fails
(roundoff in a free network) counts as a rejected step.

With ``check_rank`` (the default) the first iteration is undamped and checks the rank of the
reduced normal equations, so that a datum defect is refused (:class:`frame.errors.NotSolvableError`)
instead of being solved into noise by the damping.  Without it (free networks such as BAL
problems) every iteration is damped, starting from ``initial_damping``.

Robust estimation is iteratively reweighted: weights p_i of the groups flagged ``robust`` are
recomputed from the standardised residuals after every accepted step.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, NotSolvableError
from . import kernels
from .linear_solvers import available_backends, factorize
from .normal_equations import Linearization, NormalEquationStructure, ReducedSystem
from .problem import Problem
from .robust import RobustWeighting

__all__ = ["SolverOptions", "SolverSummary", "solve"]


@dataclass
class SolverOptions:
    """How to solve (what is free is the problem's business).

    Attributes
    ----------
    max_iterations : int
        Upper bound on linearisations (accepted and rejected steps).
    function_tolerance : float
        Converged when the relative decrease of the cost falls below this.
    step_tolerance : float
        Converged when every free increment is below this times (1 + |value|) ... in the
        whitened sense: when the predicted decrease is below ``function_tolerance`` * cost.
    initial_damping : float
        Marquardt lambda after the undamped first iteration, relative to diag(N).
    robust : RobustWeighting
        Applied to the residual groups with ``robust=True``.
    linear_solver : str or None
        ``"cholmod"``, ``"cholespy"`` or ``"scipy"``; None picks the fastest installed.
    check_rank : bool
        Refuse a singular first system (datum defect); the first step is then undamped.  False
        for free networks (a BAL problem): every step is damped, from ``initial_damping`` on.
    progress : bool
        Report iterations on stderr when a solve takes longer than a few seconds.
    """

    max_iterations: int = 50
    function_tolerance: float = 1e-10
    step_tolerance: float = 1e-10
    initial_damping: float = 1e-4
    robust: RobustWeighting = field(default_factory=RobustWeighting)
    linear_solver: str | None = None
    check_rank: bool = True
    progress: bool = False

    def validate(self):
        """Refuse options that cannot mean anything, naming the field and the value found."""
        count = self.max_iterations
        if isinstance(count, (bool, np.bool_)) or not isinstance(count, (int, np.integer)) or count < 1:
            raise InputError(f"SolverOptions.max_iterations: expected an integer >= 1, found {count!r}")
        for name in ("function_tolerance", "step_tolerance", "initial_damping"):
            value = getattr(self, name)
            is_number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            if not (is_number and np.isfinite(value) and value > 0):
                raise InputError(f"SolverOptions.{name}: expected a finite positive number, found {value!r}")
        if self.linear_solver is not None and self.linear_solver not in available_backends():
            raise InputError(
                f"SolverOptions.linear_solver: expected one of {available_backends()}, found {self.linear_solver!r}"
            )
        if self.robust is not None and not isinstance(self.robust, RobustWeighting):
            raise InputError(f"SolverOptions.robust: expected None or a RobustWeighting, found {self.robust!r}")


@dataclass
class SolverSummary:
    """What happened: costs, iterations, timings (seconds), termination."""

    converged: bool
    iterations: int
    initial_cost: float
    final_cost: float
    message: str
    seconds: dict
    cost_history: list
    weights: list = None


class _InvalidStep(Exception):
    """The damped reduced system could not be factorised (treated as a rejected step)."""


def _apply_step(problem: Problem, structure: NormalEquationStructure, dr: np.ndarray, de: list):
    """New ambient values of every set after the step (the problem itself is not modified).

    ``de``: the step of every eliminated set, in the order of ``structure.eliminated_sets``.
    """
    new_values = {}
    for s_index, pset in enumerate(structure.reduced_sets):
        a, b = structure.set_offset[s_index], structure.set_offset[s_index + 1]
        delta = dr[a:b].reshape(len(pset), pset.tangent_dim)
        new_values[pset.name] = pset.manifold.plus(pset.values, delta)
    for eliminated, step in zip(structure.eliminated_sets, de):
        pset = eliminated.parameter_set
        new_values[pset.name] = pset.manifold.plus(pset.values, step)
    return new_values


def _predicted_decrease(structure, lin: Linearization, dr, de):
    """L(0) - L(dx) of the linear model: 1/2 |r|^2 - 1/2 |r + J dx|^2."""
    problem = structure.problem
    total = 0.0
    compiled = kernels.available()
    for g, group in enumerate(problem.residual_groups):
        r = lin.residuals[g]
        jdx = np.zeros_like(r)
        for position, name in enumerate(group.parameter_sets):
            pset = problem.parameter_sets[name]
            index = group.indices[position]
            if compiled:  # J_i dx_i with the gather of the step in one pass
                if pset.eliminate:
                    step = de[structure.eliminated_index[name]]
                else:
                    s = structure.set_index[name]
                    step = dr[structure.set_offset[s] : structure.set_offset[s + 1]]
                step = np.ascontiguousarray(step).reshape(len(pset), pset.tangent_dim, 1)
                kernels.matmul_gather_scatter(lin.jacobians[g][position], step, index, jdx.reshape(len(r), -1, 1))
                continue
            if pset.eliminate:
                step = de[structure.eliminated_index[name]][index]
            else:
                s = structure.set_index[name]
                offsets = structure.node_offsets(s, index)
                step = dr[offsets[:, None] + np.arange(pset.tangent_dim)]
            jdx += np.einsum("nmk,nk->nm", lin.jacobians[g][position], step)
        total += 0.5 * float(np.sum(r * r) - np.sum((r + jdx) ** 2))
    return total


def robust_weights(problem: Problem, lin: Linearization, robust: RobustWeighting):
    """Per-group weights (None for groups that are not robust) from standardised residuals.

    One weight per observation, from its whitened residual W (f(x) - l)
    (:meth:`ResidualGroup.standardized`): for correlated components the observation as a whole
    is down-weighted, on its Mahalanobis norm (:mod:`frame.adjustment.robust`).
    """
    if robust.kind == "none":
        return None
    out = []
    for group, raw in zip(problem.residual_groups, lin.raw_residuals):
        out.append(robust.weights(group.standardized(raw)) if group.robust else None)
    return out


def solve(problem: Problem, options: SolverOptions | None = None, structure: NormalEquationStructure | None = None):
    """Solve ``problem`` in place (its parameter values are replaced by the estimates).

    Returns
    -------
    SolverSummary
    """
    options = options or SolverOptions()
    options.validate()
    structure = structure or NormalEquationStructure(problem)
    seconds = {"jacobian": 0.0, "normal_equations": 0.0, "linear_solve": 0.0}
    started = time.perf_counter()

    def factor(matrix, check_rank=False):
        t = time.perf_counter()
        try:
            result = factorize(matrix, check_rank=check_rank, backend=options.linear_solver, names=_names(structure))
        except NotSolvableError:
            if check_rank or damping <= 0:
                raise  # the undamped system itself is singular: a datum defect, reported as such
            raise _InvalidStep from None
        finally:
            seconds["linear_solve"] += time.perf_counter() - t
        return result

    t = time.perf_counter()
    lin = Linearization(structure)
    weights = robust_weights(problem, lin, options.robust)
    spare = None  # a linearization no longer needed, whose arrays the next one overwrites
    if weights is not None:
        lin = Linearization(structure, weights, recycle=lin)
    seconds["jacobian"] += time.perf_counter() - t
    cost = lin.cost()
    initial_cost = cost
    history = [cost]
    # With the rank check the first step is undamped (a datum defect is refused, not damped into
    # noise); without it (free networks) the damping regularises the defect from the start.
    damping = 0.0 if options.check_rank else options.initial_damping
    nu = 2.0
    converged = False
    message = "maximum number of iterations reached"
    iterations = 0
    first = True
    system, system_lin = None, None
    while iterations < options.max_iterations:
        iterations += 1
        t = time.perf_counter()
        if system_lin is not lin:  # after a rejected step the same normal equations serve again
            system, system_lin = ReducedSystem(structure, lin, recycle=system), lin
        seconds["normal_equations"] += time.perf_counter() - t
        t = time.perf_counter()
        factor_before = seconds["linear_solve"]
        try:
            dr, de, _ = system.solve(damping, factor, check_rank=first and options.check_rank)
        except _InvalidStep:
            # A damped system that roundoff made indefinite (a free network with little damping):
            # an invalid step, like a rejected one, is retried with more damping.
            seconds["normal_equations"] += time.perf_counter() - t - (seconds["linear_solve"] - factor_before)
            first = False
            damping *= nu
            nu *= 2.0
            continue
        # The factorisation inside is counted as linear_solve only.
        seconds["normal_equations"] += time.perf_counter() - t - (seconds["linear_solve"] - factor_before)
        first = False
        predicted = _predicted_decrease(structure, lin, dr, de)
        t = time.perf_counter()
        new_values = _apply_step(problem, structure, dr, de)
        old_values = {name: p.values for name, p in problem.parameter_sets.items()}
        for name, value in new_values.items():
            problem.parameter_sets[name].values = value
        trial = Linearization(structure, weights, recycle=spare)
        spare = None
        seconds["jacobian"] += time.perf_counter() - t
        new_cost = trial.cost()
        rho = (cost - new_cost) / predicted if predicted > 0 else -1.0
        if options.progress and time.perf_counter() - started > 3.0:
            print(
                f"  iteration {iterations:3d}: cost {new_cost:.6e} (was {cost:.6e}), damping {damping:.1e}",
                file=sys.stderr,
                flush=True,
            )
        if np.isfinite(new_cost) and rho > 0:
            relative_decrease = (cost - new_cost) / max(cost, 1e-300)
            previous, lin = lin, trial
            cost = new_cost
            if weights is not None:
                new_weights = robust_weights(problem, lin, options.robust)
                change = max(float(np.max(np.abs(a - b))) if a is not None else 0.0 for a, b in zip(new_weights, weights))
                weights = new_weights
                lin = Linearization(structure, weights, recycle=previous)
                previous = trial
                cost = lin.cost()
            else:
                change = 0.0
            spare = previous
            history.append(cost)
            damping = (damping if damping > 0 else options.initial_damping) * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            if (relative_decrease < options.function_tolerance or predicted < options.step_tolerance * max(cost, 1e-300)) and change < 1e-3:
                converged = True
                message = "converged: relative decrease of the cost below tolerance"
                break
        else:
            spare = trial
            for name, value in old_values.items():
                problem.parameter_sets[name].values = value
            damping = (damping if damping > 0 else options.initial_damping) * nu
            nu *= 2.0
            if predicted <= options.step_tolerance * max(cost, 1e-300) and predicted >= 0:
                # The model predicts no decrease: the current point is stationary.
                converged = True
                message = "converged: no further decrease possible"
                break
    seconds["total"] = time.perf_counter() - started
    return SolverSummary(
        converged=converged,
        iterations=iterations,
        initial_cost=initial_cost,
        final_cost=cost,
        message=message,
        seconds=seconds,
        cost_history=history,
        weights=weights,
    )


def _names(structure: NormalEquationStructure):
    def name(column: int) -> str:
        s = int(np.searchsorted(structure.set_offset, column, side="right") - 1)
        pset = structure.reduced_sets[s]
        local = column - structure.set_offset[s]
        block, coordinate = divmod(int(local), pset.tangent_dim)
        label = pset.ids[block] if pset.ids is not None else block
        return f"{pset.name}[{label}] coordinate {coordinate}"

    return name
