"""Compiled (numba) twins of the quintic Bézier curve evaluation and bracketed Newton solves of
:mod:`headneck.muscles.curves._bezier`, used by :mod:`headneck.muscles._numba`.
"""

from __future__ import annotations

import inspect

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
def _solve_workspace(m):
    """The arrays of a joint solve of m rows: power-basis coefficients gc (m, 6), each row's flat segment
    index, and the iterate u with its bracket lo, hi (m,) (:func:`_bracket`, :func:`_solve`)."""
    fw = np.empty((3, m))
    return np.empty((m, 6)), np.empty(m, np.int64), fw[0], fw[1], fw[2]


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
    """Number of interior samples k = 1 .. K-2 with coef[f, off + k] - xi <= 0, by bisection.

    Equal to counting them when the samples are non-decreasing in k: rounding is monotone,
    so the computed differences are non-decreasing too and the samples that pass form a
    prefix (a NaN xi passes none, as when counting).
    """
    a = 1
    b = _K - 1
    while a < b:
        mid = (a + b) // 2
        if coef[f, off + mid] - xi <= 0.0:
            a = mid + 1
        else:
            b = mid
    return a - 1


@njit(**_JIT)
def _first_positive_damped(coef, f, A, beta, c):
    """As :func:`_first_positive` for the samples A y_k + beta x_k + c, A, beta >= 0 (each
    rounded operation is monotone in its operands, so non-decreasing samples give
    non-decreasing values)."""
    a = 1
    b = _K - 1
    while a < b:
        mid = (a + b) // 2
        if A * coef[f, 12 + _K + mid] + beta * coef[f, 12 + mid] + c <= 0.0:
            a = mid + 1
        else:
            b = mid
    return a - 1


@njit(**_JIT)
def _solve(gc, m, u, lo, hi):
    """Roots in [0, 1] of the m increasing quintics gc (power basis), from the start u, lo, hi.

    ``solve_monotone_quintic`` step for step: Newton with bisection fallback inside the
    bracket, and its joint stopping rule: after the first sweep k in which every row's step
    is <= tol and no row bisected (else after max_iter sweeps), every row holds its k-th
    iterate.

    The sweeps are the numpy ones, except that a row is no longer computed once its state
    (u, lo, hi) is periodic: a sweep is a deterministic map of that state, so when u does
    not move (period 1: the next sweep sees the same g and sets the same bracket end to the
    same u) or the state equals the one two sweeps back (period 2), all its later iterates
    and per-sweep flags are known (by the parity of the sweep). A row whose root lies at a
    collapsed bracket (typically an abscissa clamped to a curve end) bisects in place for
    ever, which keeps the numpy loop sweeping every row up to max_iter; here those sweeps
    cost nothing. Same numbers, without the idle work.
    """
    fw = np.empty((5, m))
    u2 = fw[0]  # state at the start of the sweep before the previous one
    lo2 = fw[1]
    hi2 = fw[2]
    up0 = fw[3]  # periodic rows: iterate after even / odd sweeps
    up1 = fw[4]
    bw = np.empty((4, m), np.bool_)
    fp0 = bw[0]  # periodic rows: flag of even / odd sweeps
    fp1 = bw[1]
    pf = bw[2]  # flag of the previous sweep
    periodic = bw[3]
    act = np.empty(m, np.int64)  # rows still computed
    for r in range(m):
        u2[r] = np.nan
        lo2[r] = np.nan
        hi2[r] = np.nan
        pf[r] = False
        periodic[r] = False
        act[r] = r
    na = m
    bad0 = 0  # periodic rows whose flag fails at even / odd sweeps
    bad1 = 0
    kstop = _MAX_ITER
    for k in range(1, _MAX_ITER + 1):
        par = k % 2
        all_ok = (bad1 if par else bad0) == 0  # rows periodic before this sweep
        new0 = 0
        new1 = 0
        nn = 0
        for t in range(na):
            r = act[t]
            c5 = gc[r, 5]
            c4 = gc[r, 4]
            c3 = gc[r, 3]
            c2 = gc[r, 2]
            c1 = gc[r, 1]
            ur = u[r]
            g = ((((c5 * ur + c4) * ur + c3) * ur + c2) * ur + c1) * ur + gc[r, 0]
            dg = ((((5.0 * c5) * ur + 4.0 * c4) * ur + 3.0 * c3) * ur + 2.0 * c2) * ur + c1
            lo0 = lo[r]
            hi0 = hi[r]
            lor = lo0
            hir = hi0
            if g < 0.0:
                lor = ur
            else:
                hir = ur
            un = ur - g / dg
            bad = False
            if not (un >= lor and un <= hir):  # also NaN / inf from dg == 0
                un = 0.5 * (lor + hir)
                bad = True
            flag = (abs(un - ur) <= _TOL) & (not bad)  # a NaN step never passes, as in numpy
            all_ok = all_ok & flag
            u[r] = un
            lo[r] = lor
            hi[r] = hir
            if un == ur:  # period 1: every later sweep repeats this one
                periodic[r] = True
                up0[r] = un
                up1[r] = un
                fp0[r] = flag
                fp1[r] = flag
            elif un == u2[r] and lor == lo2[r] and hir == hi2[r]:  # period 2
                periodic[r] = True
                if par:
                    up1[r] = un
                    fp1[r] = flag
                    up0[r] = ur
                    fp0[r] = pf[r]
                else:
                    up0[r] = un
                    fp0[r] = flag
                    up1[r] = ur
                    fp1[r] = pf[r]
            else:
                u2[r] = ur
                lo2[r] = lo0
                hi2[r] = hi0
                pf[r] = flag
                act[nn] = r
                nn += 1
                continue
            new0 += not fp0[r]
            new1 += not fp1[r]
        na = nn
        bad0 += new0
        bad1 += new1
        if all_ok:
            kstop = k
            break
        if na == 0:  # every row periodic: the first later sweep whose parity passes
            if k + 1 <= _MAX_ITER and (bad1 if (k + 1) % 2 else bad0) == 0:
                kstop = k + 1
            elif k + 2 <= _MAX_ITER and (bad1 if par else bad0) == 0:
                kstop = k + 2
            break
    for r in range(m):
        if periodic[r]:
            u[r] = up1[r] if kstop % 2 else up0[r]


@njit(**_JIT)
def _segment_of(breaks, index, c, xi):
    """The flat index of curve ``c``'s Bézier segment holding the abscissa ``xi`` (an interior breakpoint
    belongs to the right-hand segment; nseg + 1 breakpoints per curve)."""
    off = index[c, 0]
    seg = 0
    for k in range(1, index[c, 1]):
        if breaks[off + c + k, 0] <= xi:
            seg += 1
    return off + seg


@njit(**_JIT)
def _start(coef, index, c, f, xi, r, u, lo, hi):
    """Row ``r``'s Newton start and bracket (:func:`_bracket`) for ``x(u) = xi`` on segment ``f`` of curve
    ``c``: the samples x(u_k) - xi <= 0 counted over the interior samples."""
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
    """Values and slopes of curves cids[r] at x[r], r < m, in one joint solve.

    As ``BezierCurveSet._prepare`` / ``_finish`` (and ``evaluate_together`` when cids span
    several sets): clamp to the Bézier domain, pick the segment (an interior breakpoint
    belongs to the right-hand segment), solve x(u) = x, then y(u) and dy/dx; linear
    extrapolation outside the domain.
    """
    gc, flat, u, lo, hi = _solve_workspace(m)
    for r in range(m):
        c = cids[r]
        x0 = ends[c, 0]
        x1 = ends[c, 1]
        xr = x[r]
        xi = x0 if xr < x0 else xr  # np.maximum (NaN propagates)
        xi = x1 if xi > x1 else xi  # np.minimum
        f = _segment_of(breaks, index, c, xi)
        flat[r] = f
        for k in range(6):
            gc[r, k] = coef[f, k]
        gc[r, 0] -= xi
        _start(coef, index, c, f, xi, r, u, lo, hi)
    _solve(gc, m, u, lo, hi)
    for r in range(m):
        c = cids[r]
        f = flat[r]
        yv, dydu = _horner(coef, f, 6, u[r])
        _, dxdu = _horner(coef, f, 0, u[r])
        d = dydu / dxdu
        xr = x[r]
        x0 = ends[c, 0]
        x1 = ends[c, 1]
        if xr < x0:
            yv = ends[c, 2] + ends[c, 4] * (xr - x0)
            d = ends[c, 4]
        elif xr > x1:
            yv = ends[c, 3] + ends[c, 5] * (xr - x1)
            d = ends[c, 5]
        y[r] = yv
        dy[r] = d
