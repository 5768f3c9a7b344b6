"""Compiled (numba) twins of the quintic Bézier curve evaluation and bracketed Newton solves of
:mod:`headneck.muscles.curves._bezier`, used by :mod:`headneck.muscles._numba`: one row at a time,
with the numpy twin's operations in the same order (``fastmath=False``: no fused multiply-adds), so
given equal inputs the roots, values and slopes are bit for bit the numpy ones.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
from numba import njit

from .curves import _bezier


_JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

#: Samples per Bézier segment of the initial bracket (``_bezier._SAMPLES``) [-].
_K = _bezier._SAMPLES
#: Step on the Bézier parameter that ends the Newton iteration, and the sweep cap
#: (``solve_monotone_quintic``'s defaults, which the numpy path uses) [-].
_TOL = float(inspect.signature(_bezier.solve_monotone_quintic).parameters["tol"].default)
_MAX_ITER = int(inspect.signature(_bezier.solve_monotone_quintic).parameters["max_iter"].default)
if _K != 33:  # the bracket start u_j = j / (K - 1) is exact only for a power-of-two step
    raise ImportError(f"headneck.muscles._numba assumes 33 Bezier samples; _bezier has {_K}")
#: First columns of the x samples and y samples in a row of the coefficient table (after the six x and
#: six y power-basis coefficients; ``_numba.build_tables``).
_XS, _YS = 12, 12 + _K


# --------------------------------------------------------------------------------------
# Bézier machinery
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def _horner(coef, f, off, u):
    """Value and u-derivative of the quintic in coef[f, off:off + 6] (as ``_bezier._horner``)."""
    c0 = coef[f, off]
    c1 = coef[f, off + 1]
    c2 = coef[f, off + 2]
    c3 = coef[f, off + 3]
    c4 = coef[f, off + 4]
    c5 = coef[f, off + 5]
    p = ((((c5 * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
    dp = (((5.0 * c5 * u + 4.0 * c4) * u + 3.0 * c3) * u + 2.0 * c2) * u + c1
    return p, dp


@njit(**_JIT)
def _bracket(r, j, g_lo, g_hi, u, lo, hi):
    """Start of row r from its bracketing sample pair j (``solve_monotone_quintic``)."""
    ulo = j / (_K - 1.0)  # == np.linspace(0, 1, 33)[j] exactly (a power-of-two step)
    uhi = (j + 1) / (_K - 1.0)
    denom = g_hi - g_lo
    frac = -g_lo / denom if denom > 0.0 else 0.5
    if frac < 0.0:  # np.clip(frac, 0, 1)
        frac = 0.0
    if frac > 1.0:
        frac = 1.0
    u[r] = ulo + frac * (uhi - ulo)
    lo[r] = ulo
    hi[r] = uhi


@njit(**_JIT)
def _first_positive(coef, f, off, xi):
    """Number of interior samples k = 1 .. K-2 with coef[f, off + k] - xi <= 0, by a branch-free
    bisection (the largest such k, halving steps from (K - 1) / 2).

    Equal to counting them when the samples are non-decreasing in k: rounding is monotone,
    so the computed differences are non-decreasing too and the samples that pass form a
    prefix (a NaN xi passes none, as when counting).
    """
    j = 0
    s = (_K - 1) // 2
    while s >= 1:
        j += s * (coef[f, off + j + s] - xi <= 0.0)
        s //= 2
    return j


@njit(**_JIT)
def _first_positive_damped(coef, f, A, beta, c):
    """As :func:`_first_positive` for the samples A y_k + beta x_k + c, A, beta >= 0 (each
    rounded operation is monotone in its operands, so non-decreasing samples give
    non-decreasing values)."""
    j = 0
    s = (_K - 1) // 2
    while s >= 1:
        j += s * (A * coef[f, _YS + j + s] + beta * coef[f, _XS + j + s] + c <= 0.0)
        s //= 2
    return j


@njit(**_JIT)
def _workspace(m):
    """The arrays of a solve of m rows (:func:`_hermite`, :func:`_solve`): power-basis coefficients gc
    (6, m), the iterate u and its bracket lo, hi, g at the bracketing sample pair g_lo, g_hi (m,), and
    each row's pair j (then the scratch of :func:`_solve`), flat segment index and the caller's index
    of the row (m,)."""
    return _workspace_of(np.empty((11, m)), np.empty((3, m), np.int64))


@njit(**_JIT)
def _workspace_of(w, iw):
    """:func:`_workspace`'s arrays as views of the caller's ``w`` (11, m) and ``iw`` (3, m) int64 (kept by a caller
    that solves the same number of rows at every call: the compiled right-hand side's plan)."""
    return w[:6], w[6], w[7], w[8], w[9], w[10], iw[0], iw[1], iw[2]


@njit(**_JIT)
def _hermite(gc, j, g_lo, g_hi, u, lo, hi, m):
    """Starts u and brackets lo, hi of the m rows of the quintics gc (6, m) from their bracketing sample
    pairs j with g there: ``_bezier.hermite_start`` (the quintic Hermite interpolant of the inverse u(g)
    at g = 0, else the linear one). Selects instead of branches, so the loop vectorizes."""
    for r in range(m):
        lor = j[r] / (_K - 1.0)  # == np.linspace(0, 1, 33)[j] exactly (a power-of-two step)
        hir = (j[r] + 1) / (_K - 1.0)
        hs = hir - lor
        den = g_hi[r] - g_lo[r]
        pos = den > 0.0
        t = -g_lo[r] / den if pos else 0.5
        t = 0.0 if t < 0.0 else t  # np.clip(t, 0, 1)
        t = 1.0 if t > 1.0 else t
        c1 = gc[1, r]
        c2 = gc[2, r]
        c3 = gc[3, r]
        c4 = gc[4, r]
        c5 = gc[5, r]
        d1_lo = ((((5.0 * c5) * lor + 4.0 * c4) * lor + 3.0 * c3) * lor + 2.0 * c2) * lor + c1  # _bezier._slopes
        d2_lo = (((20.0 * c5) * lor + 12.0 * c4) * lor + 6.0 * c3) * lor + 2.0 * c2
        d1_hi = ((((5.0 * c5) * hir + 4.0 * c4) * hir + 3.0 * c3) * hir + 2.0 * c2) * hir + c1
        d2_hi = (((20.0 * c5) * hir + 12.0 * c4) * hir + 6.0 * c3) * hir + 2.0 * c2
        s = 1.0 - t
        q0 = 1.0 / d1_lo
        q1 = 1.0 / d1_hi
        w = den * (t * s)
        uh = (lor + hs * (t * t * t * (10.0 + t * (6.0 * t - 15.0)))
              + w * (q0 * s * s * (1.0 + 3.0 * t) - q1 * t * t * (4.0 - 3.0 * t))
              - 0.5 * w * w * (s * d2_lo * q0 * q0 * q0 + t * d2_hi * q1 * q1 * q1))
        ok = pos & (uh >= lor) & (uh <= hir)
        u[r] = uh if ok else lor + t * hs
        lo[r] = lor
        hi[r] = hir


@njit(**_JIT)
def _sweep(gc, u, lo, hi, r):
    """One step of row r (Newton, bisection if it leaves the bracket) on u, lo, hi; whether the row is done
    (a Newton step <= tol, or an exact repeat; a NaN step never passes, as in numpy)."""
    c5 = gc[5, r]
    c4 = gc[4, r]
    c3 = gc[3, r]
    c2 = gc[2, r]
    c1 = gc[1, r]
    ur = u[r]
    g = ((((c5 * ur + c4) * ur + c3) * ur + c2) * ur + c1) * ur + gc[0, r]
    dg = ((((5.0 * c5) * ur + 4.0 * c4) * ur + 3.0 * c3) * ur + 2.0 * c2) * ur + c1
    neg = g < 0.0
    lor = ur if neg else lo[r]
    hir = hi[r] if neg else ur
    un = ur - g / dg
    bad = not ((un >= lor) & (un <= hir))  # also NaN / inf from dg == 0
    un = 0.5 * (lor + hir) if bad else un
    u[r] = un
    lo[r] = lor
    hi[r] = hir
    return ((abs(un - ur) <= _TOL) & (not bad)) | (un == ur)


@njit(**_JIT)
def _solve(gc, u, lo, hi, m, act):
    """Roots in [lo, hi] of the m increasing quintics gc[:, r] (power basis) from the starts u:
    ``solve_monotone_quintic``'s iteration, each row stopping on its own (after its first Newton step
    <= tol, or when an iterate repeats exactly, else after max_iter steps), in sweeps over the rows
    still iterating: the first over all rows (a loop that vectorizes; from the Hermite start almost
    every row is done after it), the others over the rest. ``act`` (>= m,) int64 scratch."""
    for r in range(m):
        act[r] = _sweep(gc, u, lo, hi, r)  # done flags, then (in place) the rows not done
    na = 0
    for r in range(m):
        done = act[r]
        act[na] = r
        na += 1 - done
    for _ in range(1, _MAX_ITER):
        if na == 0:
            break
        nn = 0
        for t in range(na):
            r = act[t]
            act[nn] = r
            nn += 1 - _sweep(gc, u, lo, hi, r)
        na = nn


@njit(**_JIT)
def _segment_of(breaks, index, c, xi):
    """The flat index of curve ``c``'s Bézier segment holding the abscissa ``xi`` (an interior breakpoint
    belongs to the right-hand segment; nseg + 1 breakpoints per curve, from row ``index[c, 4]`` of ``breaks``)."""
    boff = index[c, 4]
    seg = 0
    for k in range(1, index[c, 1]):
        seg += breaks[boff + k, 0] <= xi
    return index[c, 0] + seg


@njit(**_JIT)
def _start(coef, index, c, f, xi, r, u, lo, hi):
    """Row ``r``'s linear Newton start and bracket (:func:`_bracket`) for ``x(u) = xi`` on segment ``f`` of
    curve ``c``: the samples x(u_k) - xi <= 0 counted over the interior samples (the derived outputs'
    tendon roots, :mod:`headneck.dynamics._compiled_tendon`; the muscle evaluation starts from
    :func:`_hermite`)."""
    j = 0
    if index[c, 2]:
        j = _first_positive(coef, f, 12, xi)
    else:
        for k in range(1, _K - 1):
            if coef[f, 12 + k] - xi <= 0.0:
                j += 1
    _bracket(r, j, coef[f, 12 + j] - xi, coef[f, 13 + j] - xi, u, lo, hi)


@njit(**_JIT)
def _curves(cids, x, m, coef, breaks, ends, index, y, dy):
    """:func:`_curves_with` on a new :func:`_workspace`."""
    _curves_with(cids, x, m, coef, breaks, ends, index, y, dy, _workspace(m))


@njit(**_JIT)
def _curves_with(cids, x, m, coef, breaks, ends, index, y, dy, ws):
    """Values and slopes of curves cids[r] at x[r], r < m, into y, dy: as ``BezierCurveSet.evaluate`` /
    ``evaluate_together`` (pick the segment, solve x(u) = x from the Hermite start, then y(u) and dy/dx;
    linear extrapolation outside the Bézier domain). An abscissa outside the domain (a quarter of the
    rows at an impact case's states: slack fibers' passive curve, slack tendons) takes the extension
    without the solve the numpy twin makes at the clamped abscissa and then discards: the same values. ``ws``: the
    solve's arrays (:func:`_workspace` of at least ``m`` rows)."""
    gc, u, lo, hi, g_lo, g_hi, jj, flat, rows = ws
    p = 0
    for r in range(m):
        c = cids[r]
        xr = x[r]
        x0 = ends[c, 0]
        x1 = ends[c, 1]
        if xr < x0:
            y[r] = ends[c, 2] + ends[c, 4] * (xr - x0)
            dy[r] = ends[c, 4]
            continue
        if xr > x1:
            y[r] = ends[c, 3] + ends[c, 5] * (xr - x1)
            dy[r] = ends[c, 5]
            continue
        if xr != xr:  # NaN: no root to find (the bracketed solve would return a finite u); NaN out, as numpy
            y[r] = math.nan
            dy[r] = math.nan
            continue
        # inside
        f = _segment_of(breaks, index, c, xr)
        rows[p] = r
        flat[p] = f
        for k in range(6):
            gc[k, p] = coef[f, k]
        gc[0, p] -= xr
        j = 0
        if index[c, 2]:
            j = _first_positive(coef, f, _XS, xr)
        else:
            for k in range(1, _K - 1):
                if coef[f, _XS + k] - xr <= 0.0:
                    j += 1
        jj[p] = j
        g_lo[p] = coef[f, _XS + j] - xr
        g_hi[p] = coef[f, _XS + 1 + j] - xr
        p += 1
    _hermite(gc, jj, g_lo, g_hi, u, lo, hi, p)
    _solve(gc, u, lo, hi, p, jj)
    for q in range(p):
        f = flat[q]
        yv, dydu = _horner(coef, f, 6, u[q])
        _, dxdu = _horner(coef, f, 0, u[q])
        r = rows[q]
        y[r] = yv
        dy[r] = dydu / dxdu
