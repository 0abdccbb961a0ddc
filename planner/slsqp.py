"""SciPy's SLSQP kernel driven directly, for the small fits called thousands of times.

:func:`scipy.optimize.minimize` wraps every run in a ScalarFunction, constraint wrappers
and bound conversions whose cost, for problems of two to twenty variables, is as large as
the problems' own evaluations.  :func:`kernel` returns the step routine that ``minimize``
calls (reverse communication), and :class:`Workspace` holds the state and buffers that
``scipy.optimize._slsqp_py._minimize_slsqp`` sets up for it: the same routine with the
same state and inputs, hence bit for bit the same iterates.  Where the installed SciPy's
kernel interface differs, :func:`kernel` returns None and callers use ``minimize``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np


@lru_cache(maxsize=1)
def kernel() -> Any:
    """SciPy's SLSQP step routine (reverse communication, SciPy >= 1.16), or None when the
    installed SciPy does not have it in the form :class:`Workspace` is set up for."""
    try:
        from scipy.optimize import _slsqp_py
        from scipy.optimize._slsqplib import slsqp
    except ImportError:
        return None
    if getattr(_slsqp_py, "slsqp", None) is not slsqp:
        return None
    return slsqp


@dataclass(frozen=True)
class Workspace:
    """The state and buffers of the kernel for ``m`` constraints (the first ``meq`` of
    them equalities) on ``n`` variables, as ``_minimize_slsqp`` sets them up; infinite
    bounds as NaN.  ``state`` and the arrays are written by the kernel."""

    state: dict[str, Any]
    indices: np.ndarray
    buffer: np.ndarray
    xl: np.ndarray
    xu: np.ndarray
    mult: np.ndarray
    c: np.ndarray
    d: np.ndarray

    @classmethod
    def of(
        cls,
        m: int,
        meq: int,
        n: int,
        lower: np.ndarray,
        upper: np.ndarray,
        ftol: float,
        maxiter: int,
    ) -> Workspace:
        """The workspace for one run with accuracy ``ftol`` and at most ``maxiter``
        iterations between bounds ``lower`` and ``upper`` ``(n,)``."""
        state = {
            "acc": ftol,
            "alpha": 0.0,
            "f0": 0.0,
            "gs": 0.0,
            "h1": 0.0,
            "h2": 0.0,
            "h3": 0.0,
            "h4": 0.0,
            "t": 0.0,
            "t0": 0.0,
            "tol": 10.0 * ftol,
            "exact": 0,
            "inconsistent": 0,
            "reset": 0,
            "iter": 0,
            "itermax": int(maxiter),
            "line": 0,
            "m": m,
            "meq": meq,
            "mode": 0,
            "n": n,
        }
        mieq = m - meq
        # Workspace sizes as SciPy computes them (worst case over the kernel's subproblems).
        size = n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n
        size += 35 * n + meq * meq + 28 + (2 * n * (n + 1) if mieq == 0 else 0)
        return cls(
            state,
            np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32),
            np.zeros(max(size, 1), dtype=np.float64),
            np.where(np.isfinite(lower), lower, np.nan),
            np.where(np.isfinite(upper), upper, np.nan),
            np.zeros(max(1, m + 2 * n + 2), dtype=np.float64),
            np.zeros((max(1, m), n), dtype=np.float64, order="F"),
            np.zeros(max(1, m), dtype=np.float64),
        )
