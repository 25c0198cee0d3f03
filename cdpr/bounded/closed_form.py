"""Pott's improved closed-form tension distribution (the straight model's ``closed_form``)."""

from __future__ import annotations

import numpy as np

from cdpr.bounded.problem import full_rank_rows
from cdpr.status import STATUS_DTYPE, STATUS_INFEASIBLE, STATUS_INVALID, STATUS_OK
from cdpr.types import FloatArray


def closed_form(
    structure: FloatArray,
    rhs: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    valid: np.ndarray,
) -> tuple[FloatArray, np.ndarray]:
    """Pott's improved closed-form tension distribution, vectorised over poses.

    tau = tau_m - A^+ (A tau_m - b) with tau_m the middle of the limits; while a cable leaves
    its limits the one with the largest violation is fixed at that limit and the remaining
    cables are solved again, until all are within their limits (``ok``) or fewer cables than
    degrees of freedom remain (``infeasible``).

    Parameters
    ----------
    structure : (n, k, m) array
        A, the equilibrium matrix (k = 3 DOF).
    rhs : (n, k) array
        b, with A tau = b.
    lower, upper : (n, m) arrays
    valid : (n,) bool array
    """
    n, dof, m = structure.shape
    middle = 0.5 * (lower + upper)
    fixed = np.zeros((n, m), dtype=bool)
    fixed_value = np.zeros((n, m))
    tensions = np.full((n, m), np.nan)
    # A structure matrix of rank < dof cannot hold a general load: invalid, as for the others.
    valid = valid & full_rank_rows(structure)
    status = np.where(valid, STATUS_INFEASIBLE, STATUS_INVALID).astype(STATUS_DTYPE)
    active = valid.copy()
    tolerance = 1e-9 * (1.0 + np.abs(upper))
    for _ in range(m - dof + 1):
        if not np.any(active):
            break
        idx = np.flatnonzero(active)
        free = ~fixed[idx]
        matrix = structure[idx] * free[:, None, :]
        base = np.where(free, middle[idx], fixed_value[idx])
        defect = rhs[idx] - np.einsum("nij,nj->ni", structure[idx], base)
        gram = np.einsum("nik,njk->nij", matrix, matrix)
        # Too few independent free cables: the reduced system cannot hold the load.
        conditioned = np.linalg.cond(gram) < 1e12
        safe_gram = np.where(conditioned[:, None, None], gram, np.eye(dof))
        multipliers = np.linalg.solve(safe_gram, defect[..., None])[..., 0]
        trial = base + np.einsum("nij,ni->nj", matrix, multipliers)
        violation_low = lower[idx] - trial
        violation_high = trial - upper[idx]
        violation = np.where(free, np.maximum(violation_low, violation_high), -np.inf)
        worst = np.argmax(violation, axis=1)
        worst_violation = violation[np.arange(idx.size), worst]
        within = conditioned & (worst_violation <= tolerance[idx, 0])
        done = idx[within]
        tensions[done] = np.clip(trial[within], lower[done], upper[done])
        status[done] = STATUS_OK
        active[done] = False
        # Fix the worst cable of the others at the limit it violates.
        again = conditioned & ~within
        rows = idx[again]
        cables = worst[again]
        fixed[rows, cables] = True
        fixed_value[rows, cables] = np.where(
            violation_low[again, cables] > violation_high[again, cables],
            lower[rows, cables],
            upper[rows, cables],
        )
        active[idx[~conditioned]] = False
        too_few = (m - fixed[rows].sum(axis=1)) < dof
        active[rows[too_few]] = False
    return tensions, status
