"""Compiled (numba) evaluation of the Millard2012 muscle set: the same numbers as the numpy path.

:meth:`headneck.muscles.MuscleSet.evaluate` spends its time, on the HYOID model's 72 muscles,
in the per-call overhead of many small numpy operations (Newton on quintic Bézier segments
for the curve inverses, the damped fiber-velocity root). This module does the same
arithmetic in one compiled loop over the muscles.

**Same results.** Every formula is written in the same order of operations as the numpy
path in :mod:`headneck.muscles.mtu` and :mod:`headneck.muscles.curves._bezier`, with IEEE
semantics (``fastmath=False``, ``error_model="numpy"``: no fused multiply-adds, division by
zero gives inf/NaN as in numpy). The bracketed Newton iteration of
:func:`~headneck.muscles.curves._bezier.solve_monotone_quintic` stops each row on its own
(its first Newton step below the tolerance, from the same Hermite start), so each row's
iterates are the numpy ones (:func:`~headneck.muscles._numba_bezier._solve`).
Differences can only come from the C library's ``asin``, ``sin`` and ``cos`` (numba)
versus numpy's own vectorized loops (SVML on AVX-512 machines): one ulp in the pennation
angle of ~5 % of the pennated muscle states, which moves the outputs of those states by
at most ~1e-13 relative (tendon length through cos, then the steep tendon curve); all
other values are bit for bit equal (tests/test_muscles_numba.py checks 1e-12 relative on
random states, and the Bézier and damped-velocity solves bit for bit given equal inputs).

**Covered.** Millard2012, compliant tendon damped (the HYOID case) and undamped (the inverse
force-velocity curve) in any mix, and rigid tendon, with and without the partial
derivatives; the first-order activation rate (Eq. 3). Other families keep their numpy
implementations.

**Layout.** :func:`build_tables` packs, once per muscle set, the five stacked curve sets
(active force-length, passive force-length, tendon force-length, force-velocity and, for
undamped muscles, the inverse force-velocity curve) into flat contiguous arrays indexed by
a curve id ``set * n + muscle`` (identical curves sharing their rows), and the per-muscle parameters into one (n, 13) array, so a
call passes a handful of arrays.

Compiled code is cached on disk (``cache=True``, numba's ``__pycache__`` next to this file),
so only the first process after a change pays the compilation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._numba_bezier import (_JIT, _K, _XS, _YS, _curves, _curves_with, _first_positive_damped, _hermite, _horner,
                            _solve, _workspace, _workspace_of)

# evaluate_millard_into, millard_workspace and compliant_derivatives are evaluate_millard's parts (its twin checks
# them; the compiled right-hand side and Jacobian call them on their plan's buffers)
__all__ = ['build_tables', 'evaluate_millard', 'tendon_force_millard', 'activation_rate', 'OUTPUT_FIELDS', 'N_VALUES']


from .parameters import _SIGNIFICANT_REAL  # noqa: E402

#: Rows of the output block, in :class:`~headneck.muscles.evaluation.MuscleEvaluation` field order
#: (``fiber_state_clamped``, boolean, is returned separately).
OUTPUT_FIELDS = (
    "tendon_force", "fiber_velocity", "normalized_fiber_velocity", "fiber_length",
    "normalized_fiber_length", "tendon_length", "pennation_angle", "fiber_force",
    "active_fiber_force", "passive_fiber_force", "activation", "active_force_length_multiplier",
    "force_velocity_multiplier", "passive_force_length_multiplier", "tendon_force_multiplier",
    "d_fiber_velocity_d_fiber_length", "d_fiber_velocity_d_mtu_length",
    "d_fiber_velocity_d_mtu_speed", "d_fiber_velocity_d_activation",
    "d_tendon_force_d_fiber_length", "d_tendon_force_d_mtu_length",
    "d_tendon_force_d_mtu_speed", "d_tendon_force_d_activation",
)
#: Number of value rows (before the eight partial derivatives) [-].
N_VALUES = 15

# curve sets in the tables, curve id = set * n + muscle
_AFL, _FPE, _TFL, _FV, _FVI = 0, 1, 2, 3, 4
# columns of the per-muscle parameter array
(_P_FMAX, _P_LO, _P_LTS, _P_BETA, _P_LMIN, _P_AMIN, _P_H, _P_SINMAX, _P_MAXPEN, _P_PENNATED,
 _P_VSCALE, _P_LMIN_AT, _P_UNDAMPED) = range(13)


def build_tables(curve_sets, params):
    """Pack stacked curve sets and muscle parameters into the kernel's flat arrays.

    Curves with the same segments and breakpoints (bit for bit) share their rows of ``coef`` and ``breaks``
    (every HYOID muscle has OpenSim's default curves, so the 72 x 5 curves are 5 distinct ones: the tables
    shrink from ~770 kB to ~11 kB and stay in the first-level cache between calls); the values are the same,
    only where they are read from changes.

    Parameters
    ----------
    curve_sets : sequence of BezierCurveSet
        Five sets of n curves each: active force-length, passive force-length, tendon
        force-length, force-velocity, inverse force-velocity (any set of n curves when no
        muscle is undamped; it is then never evaluated) [-].
    params : numpy.ndarray
        (n, 13) per-muscle parameters in the column order of this module's ``_P_*`` [SI].

    Returns
    -------
    tuple of numpy.ndarray
        ``(coef, breaks, ends, index, params)``: ``coef`` (rows, 78) the power-basis x and y
        coefficients and the x and y samples of each distinct segment; ``breaks`` (rows', 2) the
        x and y breakpoints of each distinct curve; ``ends`` (5 n, 6) x0, x1, y0, y1 and the left and
        right extrapolation slopes; ``index`` (5 n, 5) first segment row, segment count,
        whether the x samples (column 2) and both the x and y samples (column 3) of every
        segment are non-decreasing (then a bracketing sample pair can be found by bisection
        with the same result as counting, see :func:`_first_positive`), and the row of ``breaks`` of the
        curve's first breakpoint (column 4); ``params`` as given, C-contiguous float64.
    """
    coef, brk, ends, index = [], [], [], []
    seen = {}  # a curve's (segment rows, breakpoints) bytes -> its first rows in coef and breaks
    row = brow = 0
    for s in curve_sets:
        n, nseg = s.n, s.nseg
        rows = np.concatenate([
            s.xcoef.reshape(n * nseg, 6), s.ycoef.reshape(n * nseg, 6),
            s.xsamp.reshape(n * nseg, -1), s.ysamp.reshape(n * nseg, -1)], axis=1).reshape(n, nseg, -1)
        bk = np.stack([s.xbreak.reshape(n, -1), s.ybreak.reshape(n, -1)], axis=2)
        ends.append(np.stack([s.x0, s.x1, s.y0, s.y1, s.dydx0, s.dydx1], axis=1))
        xmono = np.all(np.diff(s.xsamp, axis=-1) >= 0.0, axis=(1, 2))
        ymono = np.all(np.diff(s.ysamp, axis=-1) >= 0.0, axis=(1, 2))
        at = np.empty((n, 2), dtype=np.int64)
        for i in range(n):
            key = (nseg, np.ascontiguousarray(rows[i]).tobytes(), np.ascontiguousarray(bk[i]).tobytes())
            if key not in seen:
                seen[key] = (row, brow)
                coef.append(rows[i])
                brk.append(bk[i])
                row += nseg
                brow += nseg + 1
            at[i] = seen[key]
        index.append(np.stack([at[:, 0], np.full(n, nseg), xmono, xmono & ymono, at[:, 1]], axis=1))
    c = lambda parts, dt=np.float64: np.ascontiguousarray(np.concatenate(parts), dtype=dt)  # noqa: E731
    return (c(coef), c(brk), c(ends), c(index, np.int64),
            np.ascontiguousarray(params, dtype=np.float64))


@njit(**_JIT)
def _linear_root(i, A, beta, c, x0, y0, d0, v, f, df):
    """Row i's root of A (y0 + d0 (v - x0)) + beta v + c = 0, on the force-velocity curve's linear extension
    from its end (x0, y0) with slope d0, into v, f = f_V(v) and df = f_V'."""
    vl = -(c + A * (y0 - d0 * x0)) / (A * d0 + beta)
    v[i] = vl
    f[i] = y0 + d0 * (vl - x0)
    df[i] = d0


@njit(**_JIT)
def _damped_velocity(n, A, beta, c, coef, breaks, ends, index, v, f, df):
    """Root v of A f_V(v) + beta v + c = 0 per muscle (``Millard2012._solve_damped_velocity``): the roots
    on the linear extensions directly, the others in one :func:`~headneck.muscles._numba_bezier._solve`
    (each row stopping on its own): :func:`_damped_velocity_with` on a new workspace."""
    _damped_velocity_with(n, A, beta, c, coef, breaks, ends, index, v, f, df, _workspace(n))


@njit(**_JIT)
def _damped_velocity_with(n, A, beta, c, coef, breaks, ends, index, v, f, df, ws):
    """:func:`_damped_velocity` with the solve's arrays ``ws`` (:func:`~headneck.muscles._numba_bezier._workspace`
    of ``n`` rows) given."""
    gc, u, lo, hi, g_lo, g_hi, jj, flat, inside = ws
    m = 0
    for i in range(n):
        Ai = A[i]
        bi = beta[i]
        ci = c[i]
        cv = _FV * n + i
        off = index[cv, 0]
        ns = index[cv, 1]
        boff = index[cv, 4]
        g_first = Ai * breaks[boff, 1] + bi * breaks[boff, 0] + ci
        g_last = Ai * breaks[boff + ns, 1] + bi * breaks[boff + ns, 0] + ci
        if g_first != g_first or g_last != g_last:  # a NaN coefficient: no root (the solve would give a finite one)
            v[i] = math.nan
            f[i] = math.nan
            df[i] = math.nan
            continue
        if g_last < 0.0:  # root right of the Bezier part (takes precedence, as in numpy)
            _linear_root(i, Ai, bi, ci, ends[cv, 1], ends[cv, 3], ends[cv, 5], v, f, df)
            continue
        if g_first > 0.0:
            _linear_root(i, Ai, bi, ci, ends[cv, 0], ends[cv, 2], ends[cv, 4], v, f, df)
            continue
        seg = 0
        for k in range(1, ns):
            seg += Ai * breaks[boff + k, 1] + bi * breaks[boff + k, 0] + ci <= 0.0
        fl = off + seg
        inside[m] = i
        flat[m] = fl
        for k in range(6):
            gc[k, m] = Ai * coef[fl, 6 + k] + bi * coef[fl, k]
        gc[0, m] += ci
        # bracket and start from the samples A y(u_k) + beta x(u_k) + c and their slopes
        j = 0
        if index[cv, 3] and 0.0 <= Ai < np.inf and 0.0 <= bi < np.inf:
            j = _first_positive_damped(coef, fl, Ai, bi, ci)
        else:
            for k in range(1, _K - 1):
                if Ai * coef[fl, _YS + k] + bi * coef[fl, _XS + k] + ci <= 0.0:
                    j += 1
        jj[m] = j
        g_lo[m] = Ai * coef[fl, _YS + j] + bi * coef[fl, _XS + j] + ci
        g_hi[m] = Ai * coef[fl, _YS + 1 + j] + bi * coef[fl, _XS + 1 + j] + ci
        m += 1
    _hermite(gc, jj, g_lo, g_hi, u, lo, hi, m)
    _solve(gc, u, lo, hi, m, jj)
    for r in range(m):
        i = inside[r]
        fl = flat[r]
        xv, dxdu = _horner(coef, fl, 0, u[r])
        yv, dydu = _horner(coef, fl, 6, u[r])
        v[i] = xv
        f[i] = yv
        df[i] = dydu / dxdu


@njit(**_JIT)
def _pennation(n, lm, P, phi, cos, sin):
    """phi, cos phi, sin phi of the constant-thickness pennation (``Millard2012._pennation``)."""
    for i in range(n):
        if P[i, _P_PENNATED] == 0.0:  # cos 0 = 1 and sin 0 = 0 exactly, as numpy's
            phi[i] = 0.0
            cos[i] = 1.0
            sin[i] = 0.0
            continue
        s = P[i, _P_H] / lm[i]
        if s >= P[i, _P_SINMAX]:
            p = P[i, _P_MAXPEN]
        else:
            p = math.asin(1.0 if s > 1.0 else s)
        phi[i] = p
        cos[i] = math.cos(p)
        sin[i] = math.sin(p)


# --------------------------------------------------------------------------------------
# The muscle set
# --------------------------------------------------------------------------------------
@njit(**_JIT)
def evaluate_millard(lmt, vmt, a_raw, lm_state, compliant, any_undamped, derivatives,
                     coef, breaks, ends, index, P):
    """Millard2012 muscle set, as ``MuscleSet.evaluate``'s numpy path.

    Parameters
    ----------
    lmt, vmt, a_raw : numpy.ndarray
        MTU length [m], MTU lengthening speed [m/s], activation [-], each (n,) float64.
    lm_state : numpy.ndarray
        Fiber-length state (n,) [m] (ignored with a rigid tendon).
    compliant, any_undamped, derivatives : bool
        Compliant tendon; some muscle is undamped; compute the partial derivatives.
    coef, breaks, ends, index, P : numpy.ndarray
        The tables of :func:`build_tables`.

    Returns
    -------
    out : numpy.ndarray
        (15 or 23, n) rows in :data:`OUTPUT_FIELDS` order [SI].
    clamped : numpy.ndarray
        fiber_state_clamped (n,) bool.
    """
    n = lmt.shape[0]
    out = np.empty((23 if derivatives else N_VALUES, n))
    clamped = np.empty(n, np.bool_)
    evaluate_millard_into(lmt, vmt, a_raw, lm_state, compliant, any_undamped, derivatives, coef, breaks, ends, index,
                          P, out, clamped, *millard_workspace(n))
    return out, clamped


@njit(**_JIT)
def millard_workspace(n):
    """The work arrays of :func:`evaluate_millard_into` for ``n`` muscles: ``(w (20, n) (its rows 17 and 18 left to the
    caller: :func:`headneck.dynamics._compiled.muscle_forces_into`'s activation rate), bw (3, n) bool, cw (3, 3 n),
    cids (3 n,) int64)``, then the curves' and the fiber velocity's solves' (:func:`_numba_bezier._workspace` of 3 n
    and n rows: ``(11, 3 n)``, ``(3, 3 n)`` int64, ``(11, n)``, ``(3, n)`` int64)."""
    return (np.empty((20, n)), np.empty((3, n), np.bool_), np.empty((3, 3 * n)), np.empty(3 * n, np.int64),
            np.empty((11, 3 * n)), np.empty((3, 3 * n), np.int64), np.empty((11, n)), np.empty((3, n), np.int64))


@njit(**_JIT)
def evaluate_millard_into(lmt, vmt, a_raw, lm_state, compliant, any_undamped, derivatives, coef, breaks, ends, index,
                          P, out, clamped, w, bw, cw, cids, cs_w, cs_i, vs_w, vs_i):
    """:func:`evaluate_millard` into ``out`` ((15 or 23, n) with ``derivatives``) and ``clamped`` (n,), with the work
    arrays of :func:`millard_workspace` (``cs_*``, ``vs_*`` the curves' and the fiber velocity's solves'; a caller that
    keeps them, e.g. the compiled right-hand side's plan, allocates
    nothing here; after a compliant call they hold what :func:`compliant_derivatives` reads)."""
    n = lmt.shape[0]
    a_free = bw[0]
    lm_free = bw[1]
    buckled = bw[2]
    a = w[0]
    lm = w[1]
    lmn = w[2]
    tl = w[3]
    phi = w[4]
    cos = w[5]
    sin = w[6]
    v = w[7]
    fv = w[8]
    dfv = w[9]
    rhs = w[10]
    A = w[11]
    c = w[12]
    beta_solve = w[13]
    fvm = w[14]
    dvi = w[15]
    vn = w[16]
    for i in range(n):
        amin = P[i, _P_AMIN]
        ar = a_raw[i]
        ai = amin if ar < amin else ar  # np.clip(a_raw, amin, 1)
        ai = 1.0 if ai > 1.0 else ai
        a[i] = ai
        a_free[i] = ar >= amin and ar <= 1.0
        lmin = P[i, _P_LMIN]
        if compliant:
            ls = lm_state[i]
            lm[i] = lmin if ls < lmin else ls
            lm_free[i] = ls >= lmin
        else:
            lat = lmt[i] - P[i, _P_LTS]
            h = P[i, _P_H]
            if lat >= P[i, _P_LMIN_AT]:
                li = math.sqrt(h * h + lat * lat)
            else:
                li = lmin
            li = lmin if li < lmin else li
            lm[i] = li
            lm_free[i] = lat >= P[i, _P_LMIN_AT] and li > lmin
    _pennation(n, lm, P, phi, cos, sin)
    for i in range(n):
        lmn[i] = lm[i] / P[i, _P_LO]
        tl[i] = lmt[i] - lm[i] * cos[i]
    # the fiber curves (and the tendon curve) in one call, as evaluate_together
    nc = 3 * n if compliant else 2 * n
    xs = cw[0]
    ys = cw[1]
    dys = cw[2]
    for i in range(n):
        cids[i] = _AFL * n + i
        xs[i] = lmn[i]
        cids[n + i] = _FPE * n + i
        xs[n + i] = lmn[i]
        if compliant:
            cids[2 * n + i] = _TFL * n + i
            xs[2 * n + i] = tl[i] / P[i, _P_LTS]
    if nc == cs_w.shape[1]:
        _curves_with(cids, xs, nc, coef, breaks, ends, index, ys, dys, _workspace_of(cs_w, cs_i))
    else:  # rigid tendons: two curves a muscle
        _curves(cids, xs, nc, coef, breaks, ends, index, ys, dys)
    fal = ys[:n]
    dfal = dys[:n]
    fpe = ys[n:2 * n]
    dfpe = dys[n:2 * n]
    if compliant:
        fse = ys[2 * n:]
        dfse = dys[2 * n:]
        for i in range(n):
            rhs[i] = fse[i] / cos[i]
            A[i] = a[i] * fal[i]
            c[i] = fpe[i] - rhs[i]
            beta_solve[i] = 1.0 if P[i, _P_UNDAMPED] != 0.0 else P[i, _P_BETA]
        _damped_velocity_with(n, A, beta_solve, c, coef, breaks, ends, index, v, fv, dfv, _workspace_of(vs_w, vs_i))
        if any_undamped:
            # undamped rows: the inverse force-velocity curve at f_V = (f_T / cos - f_PE) / (a f_L)
            fvm_u = np.empty(n)
            ci = np.empty(n, np.int64)
            cf = np.empty(n, np.int64)
            for i in range(n):
                fvm[i] = (rhs[i] - fpe[i]) / A[i]
                fvm_u[i] = fvm[i] if P[i, _P_UNDAMPED] != 0.0 else 1.0
                ci[i] = _FVI * n + i
                cf[i] = _FV * n + i
            vi = np.empty(n)
            _curves(ci, fvm_u, n, coef, breaks, ends, index, vi, dvi)
            fvu = np.empty(n)
            dfvu = np.empty(n)
            _curves(cf, vi, n, coef, breaks, ends, index, fvu, dfvu)
            for i in range(n):
                if P[i, _P_UNDAMPED] != 0.0:
                    v[i] = vi[i]
                    fv[i] = fvu[i]
                    dfv[i] = dfvu[i]
        for i in range(n):
            fmax = P[i, _P_FMAX]
            beta = P[i, _P_BETA]
            cl = lm[i] <= P[i, _P_LMIN] and v[i] <= 0.0
            clamped[i] = cl
            vn = 0.0 if cl else v[i]
            fvx = 1.0 if cl else fv[i]
            active = 0.0 if cl else fmax * a[i] * fal[i] * fvx
            passive = 0.0 if cl else fmax * (fpe[i] + beta * vn)
            out[0, i] = fmax * fse[i]
            out[1, i] = vn * P[i, _P_VSCALE]
            out[2, i] = vn
            out[7, i] = active + passive
            out[8, i] = active
            out[9, i] = passive
            out[12, i] = fvx
            out[14, i] = fse[i]
        if derivatives:
            compliant_derivatives(P, any_undamped, out, w, bw, cw, clamped)
    else:
        # ---- rigid tendon ----
        cf = np.empty(n, np.int64)
        for i in range(n):
            b = tl[i] < P[i, _P_LTS] - _SIGNIFICANT_REAL
            buckled[i] = b
            dlm = 0.0 if b else vmt[i] * cos[i]
            vn[i] = dlm / P[i, _P_VSCALE]
            cf[i] = _FV * n + i
        _curves(cf, vn, n, coef, breaks, ends, index, fv, dfv)
        for i in range(n):
            fmax = P[i, _P_FMAX]
            lo = P[i, _P_LO]
            beta = P[i, _P_BETA]
            b = buckled[i]
            if b:
                fv[i] = 1.0
                dfv[i] = 0.0
            cl = lm[i] <= P[i, _P_LMIN] and vn[i] <= 0.0
            clamped[i] = cl
            active = fmax * a[i] * fal[i] * fv[i]
            passive = fmax * (fpe[i] + beta * vn[i])
            fm_raw = active + passive
            neg = fm_raw < 0.0
            if neg:
                passive = -active
                fm = 0.0
            else:
                fm = fm_raw
            if cl:
                active = 0.0
                passive = 0.0
                fm = 0.0
            vni = 0.0 if cl else vn[i]
            ft = fm * cos[i]
            out[0, i] = ft
            out[1, i] = vni * P[i, _P_VSCALE]
            out[2, i] = vni
            out[7, i] = fm
            out[8, i] = active
            out[9, i] = passive
            out[12, i] = fv[i]
            out[14, i] = ft / fmax
            if derivatives:
                s = P[i, _P_VSCALE]
                ci_ = cos[i]
                on = not (neg or cl)
                s2_over_l = sin[i] * sin[i] / lm[i]
                dlm_dlmt = ci_ if lm_free[i] else 0.0
                dcos_dlmt = s2_over_l if lm_free[i] else 0.0
                dvn_dlmt = 0.0 if b else vmt[i] * dcos_dlmt / s
                dvn_dvmt = 0.0 if b else ci_ / s
                dfm_dv = fmax * (a[i] * fal[i] * dfv[i] + beta)
                dfm_dlmt = fmax * (a[i] * dfal[i] * fv[i] + dfpe[i]) / lo * dlm_dlmt + dfm_dv * dvn_dlmt
                out[20, i] = dfm_dlmt * ci_ + fm * dcos_dlmt if on else 0.0
                out[21, i] = dfm_dv * dvn_dvmt * ci_ if on else 0.0
                out[22, i] = fmax * fal[i] * fv[i] * ci_ if (on and a_free[i]) else 0.0
                out[19, i] = 0.0
                out[15, i] = 0.0
                out[16, i] = 0.0 if cl else s * dvn_dlmt
                out[17, i] = 0.0 if cl else s * dvn_dvmt
                out[18, i] = 0.0
    for i in range(n):
        out[3, i] = lm[i]
        out[4, i] = lmn[i]
        out[5, i] = tl[i]
        out[6, i] = phi[i]
        out[10, i] = a[i]
        out[11, i] = fal[i]
        out[13, i] = fpe[i]
    return out, clamped


@njit(**_JIT)
def compliant_derivatives(P, any_undamped, out, w, bw, cw, clamped):
    """The eight partial-derivative rows 15-22 of :func:`evaluate_millard` for compliant tendons into ``out``, from the
    work arrays (``w``, ``bw``, ``cw``) and ``clamped`` of the values' call, :func:`evaluate_millard_into` (the same
    operations: its ``derivatives`` step); each row's unit is the one :func:`evaluate_millard`'s docstring gives it."""
    n = clamped.shape[0]
    a_free, lm_free = bw[0], bw[1]
    # the rows of w that evaluate_millard_into names a, lm, cos, sin, fv, dfv, A, fvm, dvi
    a, lm, cos, sin, fv, dfv, A, fvm, dvi = w[0], w[1], w[5], w[6], w[8], w[9], w[11], w[14], w[15]
    ys, dys = cw[1], cw[2]  # the curves' values and slopes: active and passive force-length, tendon
    fal, fpe, fse = ys[:n], ys[n:2 * n], ys[2 * n:3 * n]
    dfal, dfpe, dfse = dys[:n], dys[n:2 * n], dys[2 * n:3 * n]
    for i in range(n):
        fmax = P[i, _P_FMAX]
        lo = P[i, _P_LO]
        lts = P[i, _P_LTS]
        beta = P[i, _P_BETA]
        s = P[i, _P_VSCALE]
        ci_ = cos[i]
        tan = sin[i] / ci_
        drhs_dlm = -dfse[i] / (lts * ci_ * ci_) - fse[i] * tan * tan / (lm[i] * ci_)
        drhs_dlmt = dfse[i] / (lts * ci_)
        cl = clamped[i]
        nz = lm_free[i] and not cl
        dR_dv = A[i] * dfv[i] + beta
        dR_dlm = (a[i] * dfal[i] * fv[i] + dfpe[i]) / lo - drhs_dlm
        dv_dlm = -dR_dlm / dR_dv
        dv_dlmt = drhs_dlmt / dR_dv
        dv_da = -(fal[i] * fv[i]) / dR_dv
        if any_undamped and P[i, _P_UNDAMPED] != 0.0:
            dfvm_dlm = (drhs_dlm - dfpe[i] / lo) / A[i] - fvm[i] * dfal[i] / (lo * fal[i])
            dv_dlm = dvi[i] * dfvm_dlm
            dv_dlmt = dvi[i] * drhs_dlmt / A[i]
            dv_da = -dvi[i] * fvm[i] / a[i]
        out[15, i] = s * dv_dlm if nz else 0.0
        out[16, i] = 0.0 if cl else s * dv_dlmt
        out[17, i] = 0.0
        out[18, i] = 0.0 if (cl or not a_free[i]) else s * dv_da
        out[19, i] = -fmax * dfse[i] / (lts * ci_) if lm_free[i] else 0.0
        out[20, i] = fmax * dfse[i] / lts
        out[21, i] = 0.0
        out[22, i] = 0.0


@njit(**_JIT)
def tendon_force_millard(lmt, lm_state, coef, breaks, ends, index, P, ft, lm):
    """Compliant tendons: tendon force [N] and fiber length [m] into ``ft``, ``lm`` (n,) from the MTU
    lengths ``lmt`` [m] and the fiber-length states [m] — rows ``tendon_force`` and ``fiber_length``
    of :func:`evaluate_millard` with the same arithmetic (pennation, tendon length, the tendon curve),
    without the fiber curves and the fiber-velocity root, which the derived outputs do not need.
    Each curve row's root stops on its own (``_numba_bezier._solve``), so the values are
    :func:`evaluate_millard`'s bit for bit."""
    n = lmt.shape[0]
    phi, cos, sin = np.empty(n), np.empty(n), np.empty(n)
    x, y, dy = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        lmin = P[i, _P_LMIN]
        ls = lm_state[i]
        lm[i] = lmin if ls < lmin else ls
    _pennation(n, lm, P, phi, cos, sin)
    cids = np.empty(n, np.int64)
    for i in range(n):
        cids[i] = _TFL * n + i
        x[i] = (lmt[i] - lm[i] * cos[i]) / P[i, _P_LTS]
    _curves(cids, x, n, coef, breaks, ends, index, y, dy)
    for i in range(n):
        ft[i] = P[i, _P_FMAX] * y[i]


@njit(**_JIT)
def activation_rate(excitation, activation, tau_a, tau_d, amin):
    """Eq. (3) rate [1/s] and d(rate)/da [1/s], as ``first_order_activation_rate``."""
    out = np.empty((2, activation.shape[0]))
    activation_rate_into(excitation, activation, tau_a, tau_d, amin, out)
    return out


@njit(**_JIT)
def activation_rate_into(excitation, activation, tau_a, tau_d, amin, out):
    """:func:`activation_rate` into ``out`` (2, n): rows rate [1/s] and d(rate)/da [1/s]."""
    n = activation.shape[0]
    for i in range(n):
        lo = amin[i]
        e = excitation[i]
        u = lo if e < lo else e  # np.clip(excitation, amin, 1)
        u = 1.0 if u > 1.0 else u
        ar = activation[i]
        a = lo if ar < lo else ar
        a = 1.0 if a > 1.0 else a
        s = 0.5 + 1.5 * a
        rising = u > a
        tau = tau_a[i] * s if rising else tau_d[i] / s
        out[0, i] = (u - a) / tau
        if rising:
            d = (-tau - (u - a) * 1.5 * tau_a[i]) / (tau * tau)
        else:
            d = (-s + 1.5 * (u - a)) / tau_d[i]
        inside = 1.0 if (ar >= lo and ar <= 1.0) else 0.0
        out[1, i] = d * inside


# Moved to headneck.muscles._numba_bezier; re-exported for one release.
from ._numba_bezier import _MAX_ITER, _TOL, _first_positive  # noqa: E402,F401
