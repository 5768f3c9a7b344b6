"""The compiled tendon forces of the derived outputs' muscle block
(:func:`headneck.dynamics._compiled.muscle_block_kernel`): Millard2012's compliant tendon on a sequence of
output samples, each tendon root started from the previous samples' (extrapolated from the two previous
roots, then from the three previous ones: :func:`block_tendon_forces`, one muscle after the other, the
reference; :func:`block_tendon_lanes`, the same bits with the muscles as SIMD lanes, the one the block
kernel calls: measured on the example case's 1001 samples, 1.44 -> 0.83 us a sample, CPU time)."""

import math

import numpy as np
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
    are on the current segment (0-3), rows 4-5 the bracket. The outputs run :func:`block_tendon_lanes`; this
    per-muscle form is the reference the lanes are tested against bit for bit (tests/test_muscles_numba.py): keep
    it."""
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


@njit(**_JIT)
def tendon_lanes_workspace(P, ends, breaks, index, n):
    """The work arrays of :func:`block_tendon_lanes` for a block's first sample (its state carried across the
    block's samples): ``(k, lane, cx, cy, warm, ints, seg)`` with ``k`` (13, n) the per-muscle constants (l_min
    [m], h [m], pennated, sin of the largest pennation, cos of it (``math.cos`` of the same parameter as
    :func:`block_tendon_forces`), l_Ts [m], F_max [N], the tendon curve's domain ends and linear extensions
    ``ends[c, :6]`` [-]); ``lane`` (7, n) the per-sample lanes (strain, root, bracket, still iterating, domain,
    extension's force [N]); ``cx``, ``cy`` (6, n) the x(u) and y(u) power-basis coefficients of each muscle's
    current segment; ``warm`` (4, n) the last three roots and how many are on the segment (as
    :func:`block_tendon_forces`' ``work``); ``ints`` (4, n) the previous segment (-1: none), the current one,
    whether the current root started warm, and the first flat segment of the muscle's tendon curve; ``seg``
    (max segments − 1, n) the curves' interior breakpoints [-], +inf past a curve's own (which no strain inside
    the domain reaches: :func:`headneck.muscles._numba_bezier._segment_of`'s count)."""
    k = np.empty((13, n))
    ints = np.zeros((4, n), np.int64)
    ints[0, :] = -1
    most = 1
    for i in range(n):
        c = _TFL * n + i
        k[0, i], k[1, i], k[2, i], k[3, i] = P[i, _P_LMIN], P[i, _P_H], P[i, _P_PENNATED], P[i, _P_SINMAX]
        k[4, i], k[5, i], k[6, i] = math.cos(P[i, _P_MAXPEN]), P[i, _P_LTS], P[i, _P_FMAX]
        for j in range(6):
            k[7 + j, i] = ends[c, j]
        ints[3, i] = index[c, 0]
        most = max(most, index[c, 1])
    seg = np.full((most - 1, n), np.inf)
    for i in range(n):
        c = _TFL * n + i
        for j in range(1, index[c, 1]):
            seg[j - 1, i] = breaks[index[c, 4] + j, 0]
    return k, np.zeros((7, n)), np.zeros((6, n)), np.zeros((6, n)), np.zeros((4, n)), ints, seg


@njit(**_JIT)
def block_tendon_lanes(lmt, lm_state, coef, breaks, ends, index, ft, lm, ws):
    """:func:`block_tendon_forces` with the muscles as SIMD lanes: the same scalar operations in the same order
    for each muscle (no fastmath: the same bits), arranged so that LLVM's loop vectorizer runs them over the
    muscles, branch-free (selects): the pennation, strain and linear extension; the segment (a count of the
    interior breakpoints <= the strain) and the warm start; the Newton steps of :func:`_tendon_root`, every
    muscle still iterating advancing by one step per sweep, the others kept; the tendon curve's value; the
    roots kept for the next sample. Only a cold start (a new segment: :func:`_start` and the segment's
    coefficients) is per muscle. ``lmt`` [m], ``lm_state`` [m] (n,) of one sample; ``ft`` [N], ``lm`` [m] out;
    ``ws`` from :func:`tendon_lanes_workspace` (carried across the block's samples)."""
    n = lmt.shape[0]
    k, lane, cx, cy, warm, ints, seg = ws
    for i in range(n):  # pennation, strain, the linear extension
        ls = lm_state[i]
        lmi = k[0, i] if ls < k[0, i] else ls
        lm[i] = lmi
        s = k[1, i] / lmi
        sc = 1.0 if s > 1.0 else s
        cq = math.sqrt((1.0 - sc) * (1.0 + sc))
        cs = (k[4, i] if s >= k[3, i] else cq) if k[2, i] != 0.0 else 1.0
        x = (lmt[i] - lmi * cs) / k[5, i]
        lane[0, i] = x
        y = k[9, i] + k[11, i] * (x - k[7, i]) if x < k[7, i] else k[10, i] + k[12, i] * (x - k[8, i])
        lane[6, i] = k[6, i] * y
        lane[5, i] = 1.0 if (x >= k[7, i] and x <= k[8, i]) else 0.0
    cur = ints[1]
    for i in range(n):
        cur[i] = ints[3, i]
    for j in range(seg.shape[0]):  # the segment: _segment_of's count
        row = seg[j]
        for i in range(n):
            cur[i] += 1 if row[i] <= lane[0, i] else 0
    upp, up, nwarm, u = warm[0], warm[1], warm[2], warm[3]
    for i in range(n):  # the warm start (lane rows 1-4: u, lo, hi, iterating)
        inside = lane[5, i] != 0.0
        hot = inside and cur[i] == ints[0, i]
        u1 = u[i]
        ue = 3.0 * u1 - 3.0 * up[i] + upp[i] if nwarm[i] >= 3.0 else 2.0 * u1 - up[i]
        lane[1, i] = ue if (nwarm[i] >= 2.0 and ue > 0.0 and ue < 1.0) else u1
        lane[2, i] = 0.0
        lane[3, i] = 1.0
        lane[4, i] = 1.0 if inside else 0.0
        ints[2, i] = 1 if hot else 0
    for i in range(n):  # per muscle: a cold start on a new segment
        if lane[5, i] != 0.0 and ints[2, i] == 0:
            f = cur[i]
            for j in range(6):
                cx[j, i] = coef[f, j]
                cy[j, i] = coef[f, 6 + j]
            _start(coef, index, _TFL * n + i, f, lane[0, i], i, u, lane[2], lane[3])
            lane[1, i] = u[i]
    for _ in range(_MAX_ITER):  # one step of _tendon_root for every muscle still iterating
        going = 0
        for i in range(n):
            uu, lo, hi = lane[1, i], lane[2, i], lane[3, i]
            c0 = cx[0, i] - lane[0, i]
            c1, c2, c3, c4, c5 = cx[1, i], cx[2, i], cx[3, i], cx[4, i], cx[5, i]
            g = ((((c5 * uu + c4) * uu + c3) * uu + c2) * uu + c1) * uu + c0
            dg = ((((5.0 * c5) * uu + 4.0 * c4) * uu + 3.0 * c3) * uu + 2.0 * c2) * uu + c1
            lo2 = uu if g < 0.0 else lo
            hi2 = hi if g < 0.0 else uu
            un = uu - g / dg
            bad = not (un >= lo2 and un <= hi2)
            mid = 0.5 * (lo2 + hi2)
            repeat = bad and mid == uu
            new = uu if repeat else (mid if bad else un)
            done = repeat or ((not bad) and abs(un - uu) <= _TOL)
            on = lane[4, i] != 0.0
            lane[1, i] = new if on else uu
            lane[2, i] = lo2 if on else lo
            lane[3, i] = hi2 if on else hi
            still = on and not done
            lane[4, i] = 1.0 if still else 0.0
            going += 1 if still else 0
        if going == 0:
            break
    for i in range(n):  # the tendon curve at the roots (_horner's value)
        uu = lane[1, i]
        y = ((((cy[5, i] * uu + cy[4, i]) * uu + cy[3, i]) * uu + cy[2, i]) * uu + cy[1, i]) * uu + cy[0, i]
        ft[i] = k[6, i] * y if lane[5, i] != 0.0 else lane[6, i]
    for i in range(n):  # the roots kept for the next sample's start (& of flags: no short circuit to branch on)
        inside = lane[5, i] != 0.0
        hot = inside & (ints[2, i] == 1)
        upp[i] = up[i] if hot else upp[i]
        up[i] = u[i] if hot else up[i]
        nw = nwarm[i] + 1.0
        nw = 3.0 if 3.0 < nw else nw  # min(nwarm + 1, 3)
        nwarm[i] = nw if hot else (1.0 if inside else nwarm[i])
        ints[0, i] = cur[i] if inside else -1
        u[i] = lane[1, i] if inside else u[i]
