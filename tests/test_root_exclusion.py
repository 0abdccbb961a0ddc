"""The Bernstein root-free proof that lets the PH root finders skip their eigenvalue solve
(:func:`planner.curves.ph._no_unit_roots`, vectorised in
:func:`planner.heuristics.ph_chain.batch_unit_roots`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.curves import ph
from planner.heuristics import ph_chain

#: The root finders keep roots this far outside [0, 1] (clipped onto it): a root the proof
#: hides there would be one they lose.
EDGE_ALLOWANCE = 1e-9
#: The root finders keep eigenvalues this near the real axis as real roots
#: (``ph.ROOT_IMAG_TOL``): a near-real pair the proof hides would be a lost root too.
IMAG_ALLOWANCE = 1e-4
#: The batch's roots against numpy's, two eigenvalue solvers of one companion matrix: the
#: near-double roots of the cases (imaginary parts down to 1e-9) are determined only to
#: about the square root of the rounding, ~1e-8; this leaves a factor 100.
ROOT_MATCH_TOL = 1e-6
#: Evaluating a polynomial of degree <= 9 through its Bernstein form and its power form:
#: sums of at most 10 terms each bounded by ``sum |c|``, so each errs by a few ulps of that;
#: this many ulps bound the difference.
EVAL_ULPS = 16


def _eigen_unit_roots(c: np.ndarray) -> list[float]:
    """Reference: every real root in [0, 1] (within the finders' edge allowance) of the
    polynomial, from numpy's own companion-matrix roots, no proof involved."""
    degree = len(c) - 1
    while degree > 0 and c[degree] == 0.0:
        degree -= 1
    if degree == 0:
        return []
    r = np.roots(c[: degree + 1][::-1])
    return [
        float(v.real)
        for v in r
        if abs(v.imag) <= IMAG_ALLOWANCE and -EDGE_ALLOWANCE < v.real < 1.0 + EDGE_ALLOWANCE
    ]


def _random_polynomials(seed: int, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        degree = int(rng.choice([3, 4, 5, 9]))
        kind = rng.integers(3)
        if kind == 0:  # generic
            c = rng.normal(size=degree + 1) * 10.0 ** rng.uniform(-3, 3)
        elif kind == 1:  # roots placed near and inside the interval's ends
            roots = rng.choice([-1e-10, 0.0, 1e-10, 1.0 - 1e-10, 1.0, 1.0 + 1e-10, 0.5])
            others = rng.uniform(-3, 3, size=degree - 1)
            c = np.polynomial.polynomial.polyfromroots([roots, *others])
        else:  # a near-double root inside (complex pair with a tiny imaginary part)
            a, eps = rng.uniform(0, 1), 10.0 ** rng.uniform(-9, -3)
            q = np.polynomial.polynomial.polyfromroots(rng.uniform(-3, 3, size=degree - 2))
            c = np.polynomial.polynomial.polymul(q, [a * a + eps * eps, -2 * a, 1.0])
        out.append(np.asarray(c, dtype=float))
    return out


def test_a_proof_never_hides_a_root_the_eigenvalues_see() -> None:
    proven = 0
    for c in _random_polynomials(7, 4000):
        if ph._no_unit_roots(list(c)):
            proven += 1
            assert _eigen_unit_roots(c) == [], c
            # and no sign change on a dense grid either
            t = np.linspace(0.0, 1.0, 2001)
            v = np.polynomial.polynomial.polyval(t, c)
            assert np.all(v > 0) or np.all(v < 0), c
    assert proven > 200  # the test exercises the proof, not only its refusals


def test_proof_of_hand_cases() -> None:
    assert ph._no_unit_roots([1.0, 0.0, 1.0])  # 1 + t^2
    assert ph._no_unit_roots([-2.0, 1.0])  # root at 2
    assert not ph._no_unit_roots([-0.5, 1.0])  # root at 1/2
    assert not ph._no_unit_roots([0.0, 1.0])  # root at 0, on the edge
    assert not ph._no_unit_roots([1e-12, 1.0])  # root at -1e-12, within the edge allowance
    assert not ph._no_unit_roots([-1.0, 1.0])  # root at 1
    assert not ph._no_unit_roots([0.0, 0.0, 0.0])
    assert not ph._no_unit_roots([math.nan, 1.0])
    assert not ph._no_unit_roots([math.inf, 1.0])
    # 1 - 3t + 2.26 t^2 > 0 on [0, 1] (discriminant < 0) but its Bernstein coefficients
    # (1, -0.5, 0.26) change sign: not proven, the eigenvalues decide (correctly: none).
    assert not ph._no_unit_roots([1.0, -3.0, 2.26])
    assert ph._unit_root_list([1.0, -3.0, 2.26]) == []


@pytest.mark.parametrize("relative", [False, True])
def test_batch_matches_one_at_a_time(relative: bool) -> None:
    polys = [c for c in _random_polynomials(11, 3000) if len(c) == 6]
    c = np.array(polys)
    scalar = ph.unit_interval_roots if not relative else ph_chain.unit_roots
    roots, valid = ph_chain.batch_unit_roots(c, relative, scalar)
    for row, r, v in zip(c, roots, valid, strict=True):
        got = sorted(r[v].tolist())
        want = _eigen_unit_roots(row)
        if ph._no_unit_roots(list(row)):
            assert got == [] and want == []
        else:
            for t in want:
                assert min((abs(t - g) for g in got), default=math.inf) <= ROOT_MATCH_TOL


def test_bernstein_weights_reproduce_the_polynomial() -> None:
    # Independent reference: p(t) = sum_k b_k C(n, k) t^k (1 - t)^(n - k) on [0, 1].
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 101)
    for degree in (0, 1, 3, 5, 9):
        c = rng.normal(size=degree + 1)
        w = ph.bernstein_weights(degree)
        assert [len(row) for row in w] == list(range(1, degree + 2))
        b = [sum(wj * cj for wj, cj in zip(row, c, strict=False)) for row in w]
        basis = [math.comb(degree, k) * t**k * (1.0 - t) ** (degree - k) for k in range(degree + 1)]
        got = sum(bk * fk for bk, fk in zip(b, basis, strict=True))
        want = np.polynomial.polynomial.polyval(t, c)
        atol = EVAL_ULPS * np.finfo(float).eps * np.abs(c).sum()
        assert np.allclose(got, want, rtol=0.0, atol=atol)


@pytest.mark.parametrize("degree", [-1, 2.0, True, "3"])
def test_bernstein_weights_bad_degree(degree: object) -> None:
    with pytest.raises(ValueError, match="degree"):
        ph.bernstein_weights(degree)  # type: ignore[arg-type]
