"""An independent reference for planar PH quintics, for tests: everything from the
preimage's quadratic Bernstein coefficients ``w0, w1, w2`` and ``p0`` alone (hodograph
``r' = w**2``), none of :mod:`planner.curves.ph`'s own evaluation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Gauss-Legendre nodes: ``|w|**2`` and ``w**2`` are polynomials of degree 4, integrated
#: exactly by 8 nodes.
GAUSS = np.polynomial.legendre.leggauss(8)


def preimage(c: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``w(t)`` and ``w'(t)``, shapes of ``t``."""
    u = 1.0 - t
    w = c.w0 * u * u + 2.0 * c.w1 * u * t + c.w2 * t * t
    dw = 2.0 * ((c.w1 - c.w0) * u + (c.w2 - c.w1) * t)
    return w, dw


def curvature(c: Any, t: np.ndarray) -> np.ndarray:
    """Signed curvature ``Im(conj(r') r'') / |r'|**3`` with ``r' = w**2``, ``r'' = 2 w w'``."""
    w, dw = preimage(c, t)
    d1 = w * w
    d2 = 2.0 * w * dw
    return (np.conj(d1) * d2).imag / np.abs(d1) ** 3


def points(c: Any, t: np.ndarray) -> np.ndarray:
    """Positions (complex, ``(len(t),)``) by integrating the hodograph on ``[0, t]``."""
    x, wts = GAUSS
    out = []
    for tt in np.atleast_1d(t):
        s = 0.5 * tt * (x + 1.0)
        w, _ = preimage(c, s)
        out.append(c.p0 + 0.5 * tt * np.sum(wts * w * w))
    return np.array(out)


def length(c: Any) -> float:
    """Arc length, the integral of ``|w|**2`` on ``[0, 1]``."""
    x, wts = GAUSS
    w, _ = preimage(c, 0.5 * (x + 1.0))
    return float(0.5 * np.sum(wts * np.abs(w) ** 2))


def heading(c: Any, t: float) -> float:
    """Tangent angle at ``t``: the argument of ``w(t)**2``."""
    return float(np.angle(preimage(c, np.array([t]))[0][0] ** 2))


def assert_g2_chain(
    curves: list[Any],
    start: Any,
    end: Any,
    kappa_max: float,
    *,
    joint_rtol: float,
    fly_rtol: float,
    samples: int,
) -> None:
    """``curves`` (PH quintics) are flyable at ``samples`` parameters each (``|kappa| <=
    kappa_max (1 + fly_rtol)``), join in position, heading and curvature (to ``joint_rtol``
    times ``kappa_max``), and run from pose ``start`` to pose ``end``."""
    t = np.linspace(0.0, 1.0, samples)
    for c in curves:
        assert np.max(np.abs(curvature(c, t))) <= kappa_max * (1.0 + fly_rtol)
    one, zero = np.array([1.0]), np.array([0.0])
    for a, b in zip(curves[:-1], curves[1:], strict=True):
        pa = points(a, one)[0]
        assert abs(pa - b.p0) <= 1e-9 * max(1.0, abs(pa))
        assert abs(math.remainder(heading(a, 1.0) - heading(b, 0.0), 2 * math.pi)) <= 1e-9
        ka, kb = curvature(a, one)[0], curvature(b, zero)[0]
        assert abs(ka - kb) <= joint_rtol * kappa_max
    first, last = curves[0], curves[-1]
    assert abs(first.p0 - complex(start.x, start.y)) <= 1e-12 * max(1.0, abs(first.p0))
    pe = points(last, one)[0]
    assert abs(pe - complex(end.x, end.y)) <= 1e-9 * max(1.0, abs(pe))
    assert abs(math.remainder(heading(first, 0.0) - start.heading, 2 * math.pi)) <= 1e-9
    assert abs(math.remainder(heading(last, 1.0) - end.heading, 2 * math.pi)) <= 1e-9
