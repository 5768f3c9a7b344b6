"""The compiled tendon forces of the derived outputs' muscle block
(:func:`headneck.dynamics._compiled.muscle_block_kernel`): Millard2012's compliant tendon on a sequence of
output samples, each tendon root started from the previous samples' (extrapolated from the two previous
roots, then from the three previous ones: :func:`block_tendon_forces`)."""

import math

from numba import njit

from ..muscles._numba_bezier import _JIT, _MAX_ITER, _TOL, _horner, _segment_of, _start
from ..muscles._numba import _P_FMAX, _P_H, _P_LMIN, _P_LTS, _P_MAXPEN, _P_PENNATED, _P_SINMAX, _TFL


@njit(**_JIT)
def _tendon_root(coef, f, xi, u, lo, hi):
    """The parameter u in [lo, hi] where the increasing quintic x(u) of Bézier segment ``f`` (power basis in
    ``coef[f, :6]``) equals ``xi``, from the start ``u``: the Newton step with bisection fallback of
    :func:`headneck.muscles._numba_bezier._solve` for one row, stopping as each of its rows does there
    (:func:`headneck.muscles._numba_bezier._sweep`): after its first Newton step <= ``_TOL``, or when an iterate
    repeats exactly (a bisection of a collapsed bracket, e.g. a root at a curve end, which would repeat to
    ``_MAX_ITER``); ``u`` [-], ``xi`` in the curve's abscissa unit."""
    c0 = coef[f, 0] - xi
    c1, c2, c3, c4, c5 = coef[f, 1], coef[f, 2], coef[f, 3], coef[f, 4], coef[f, 5]
    for _ in range(_MAX_ITER):
        g = ((((c5 * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
        dg = ((((5.0 * c5) * u + 4.0 * c4) * u + 3.0 * c3) * u + 2.0 * c2) * u + c1
        if g < 0.0:
            lo = u
        else:
            hi = u
        un = u - g / dg
        if not (un >= lo and un <= hi):  # also NaN / inf from dg == 0
            un = 0.5 * (lo + hi)
            if un == u:  # an exact repeat: every further step gives it again
                return u
            u = un
            continue
        if abs(un - u) <= _TOL:
            return un
        u = un
    return u


@njit(**_JIT)
def block_tendon_forces(lmt, lm_state, coef, breaks, ends, index, P, ft, lm, work, seg_prev):
    """Compliant tendons on one output sample: tendon force ``ft`` [N] and fiber length ``lm`` [m] (n,)
    from the MTU lengths ``lmt`` [m] and the fiber-length states [m], the arithmetic of
    :func:`headneck.muscles._numba.tendon_force_millard` (pennation, tendon length, the tendon curve)
    except the curve's inverse: a strain outside the curve's Bézier domain takes its linear extension
    without a root (as :func:`headneck.muscles._numba_bezier._curves` there), and inside it each muscle's
    root starts from the previous samples' on the same flat segment ``seg_prev`` (-1: none) instead of the
    bracket of the 33 samples: the previous root, from the second warm sample on the linear extrapolation
    ``2 u_{k-1} − u_{k-2}`` of the two previous roots and from the third on the quadratic one
    ``3 u_{k-1} − 3 u_{k-2} + u_{k-3}`` of the three (when it lies inside the segment; measured on the
    example case, 56,000 roots: the quadratic start is within 1e-8 of the root for 64 % of them, the linear
    one for 5 %, so most roots stop after one Newton step instead of two); and the pennation's cosine
    without its angle. The same values to rounding (each root converged to ``_TOL`` on a quadratically
    converging Newton iteration), fewer sweeps and no ``asin``, ``cos``, ``sin`` per muscle. ``work`` (6, n)
    scratch kept across the block's samples: rows 3, 1, 0 the last three roots, row 2 how many of them
    are on the current segment (0-3), rows 4-5 the bracket."""
    n = lmt.shape[0]
    upp, up, warm, u, lo, hi = work[0], work[1], work[2], work[3], work[4], work[5]
    for i in range(n):
        lmin = P[i, _P_LMIN]
        ls = lm_state[i]
        lmi = lmin if ls < lmin else ls
        lm[i] = lmi
        # cos φ of the constant-thickness pennation (Millard2012._pennation): cos(asin s) = √((1 − s)(1 + s))
        # without the angle, which no output needs
        cos = 1.0
        if P[i, _P_PENNATED] != 0.0:
            s = P[i, _P_H] / lmi
            if s >= P[i, _P_SINMAX]:
                cos = math.cos(P[i, _P_MAXPEN])
            else:
                s = 1.0 if s > 1.0 else s
                cos = math.sqrt((1.0 - s) * (1.0 + s))
        c = _TFL * n + i
        x = (lmt[i] - lmi * cos) / P[i, _P_LTS]
        x0, x1 = ends[c, 0], ends[c, 1]
        if not (x >= x0 and x <= x1):  # outside the Bézier domain (or NaN): the linear extension
            seg_prev[i] = -1
            y = ends[c, 2] + ends[c, 4] * (x - x0) if x < x0 else ends[c, 3] + ends[c, 5] * (x - x1)
            ft[i] = P[i, _P_FMAX] * y
            continue
        f = _segment_of(breaks, index, c, x)
        if seg_prev[i] == f:  # warm: from the previous roots, bracket the whole segment
            lo[i], hi[i] = 0.0, 1.0
            u1 = u[i]
            if warm[i] >= 2.0:
                ue = 3.0 * u1 - 3.0 * up[i] + upp[i] if warm[i] >= 3.0 else 2.0 * u1 - up[i]
                if ue > 0.0 and ue < 1.0:
                    u[i] = ue
            u[i] = _tendon_root(coef, f, x, u[i], lo[i], hi[i])
            upp[i], up[i] = up[i], u1
            warm[i] = min(warm[i] + 1.0, 3.0)
        else:
            _start(coef, index, c, f, x, i, u, lo, hi)
            u[i] = _tendon_root(coef, f, x, u[i], lo[i], hi[i])
            warm[i] = 1.0
        seg_prev[i] = f
        y, _ = _horner(coef, f, 6, u[i])
        ft[i] = P[i, _P_FMAX] * y
