"""The compiled solver Jacobian (numba) behind :func:`headneck.dynamics.kernels.fused_jacobian`: the partials of the
compiled terms of :mod:`headneck.dynamics.fused` and the reduced solve in one call.

The muscles' paths, Millard2012 evaluation with its derivatives, Eq. (3), the line-element Hessian pieces,
the bushings' and the point forces' partials and the reduced solve (``cholesky``, ``cholesky_solve``) are the
shared compiled cores of :mod:`headneck.dynamics._compiled` and :mod:`headneck.muscles._numba`; this module
sums their results into ``∂ẋ/∂x`` as :meth:`headneck.dynamics.HeadNeckSystem.jacobian_generic` (its numpy
twin, checked by ``tests/test_twins.py``) does with the contributors' ``partials``. Its line-Hessian sum over
each segment's non-zero rows is the compiled twin of the assembly ``dmatᵀ W dmat − duᵀ W du + kmat`` of
``LinePaths._weighted_hessian_compiled`` (:mod:`headneck.dynamics.partials`): the same sum, not a second law.
"""

import math

import numpy as np
from numba import njit

from ..muscles._numba_bezier import _JIT
from ..muscles._numba import activation_rate, evaluate_millard
from ._compiled import (_stiffness_from_body_sums, bushing_partials_kernel, cholesky, cholesky_solve,
                        point_stiffness_kernel)
from ._compiled_paths import add_point_gradients, body_points, path_kernel_sparse, segment, segment_column
from ._compiled_rhs import point_forces


@njit(**_JIT)
def _segment_hessian(rot, org, jw, support, ancestor, point_body, point_local, seg_from, seg_to, seg_muscle, tension,
                     h):
    """``Σ_e T_e ∂²l_e/∂θ²`` [N m/rad] of the straight segments (muscle ``seg_muscle[s]`` with tension ``tension``
    [N]) added to ``h`` (nv, nv; both triangles): per segment ``(T/l) D_sᵀ (I − u uᵀ) D_s`` with
    ``D_s = J_p,to − J_p,from`` (the point Jacobians, world frame) over the joints moving either end, written as
    ``(T/l) Σ_i (e_iᵀ D_s)ᵀ (e_iᵀ D_s)`` with ``e_1``, ``e_2`` orthonormal to ``u`` (two rank-one terms instead of
    ``D_sᵀ D_s − (uᵀ D_s)ᵀ (uᵀ D_s)``'s four), plus ``K(T g)``, the fixed-force stiffness of the weighted point
    gradients (:func:`headneck.dynamics._compiled._stiffness_from_body_sums`). The same sums as
    :func:`headneck.dynamics._compiled.line_partials_kernel` and ``LinePaths._weighted_hessian_compiled`` (its
    twin :meth:`headneck.dynamics.partials.LinePaths.weighted_hessian`), to rounding."""
    nv = jw.shape[1]
    nb = support.shape[0]
    npts = point_body.shape[0]
    pts = np.empty((npts, 3))
    body_points(rot, org, point_body, point_local, np.empty((npts, 3)), pts)
    fb = np.zeros((nb, 3))
    pb = np.zeros((nb, 3, 3))
    y1 = np.empty(nv)
    y2 = np.empty(nv)
    for s in range(seg_from.shape[0]):
        a, c, e = seg_from[s], seg_to[s], seg_muscle[s]
        ba, bc = point_body[a], point_body[c]
        ln, u0, u1, u2 = segment(pts, a, c)
        t = tension[e]
        w = t / ln
        # e1: the axis least along u, made orthogonal to u and normalized; e2 = u × e1
        if abs(u0) < 0.9:
            t0, t1, t2 = 1.0 - u0 * u0, -u0 * u1, -u0 * u2
        else:
            t0, t1, t2 = -u1 * u0, 1.0 - u1 * u1, -u1 * u2
        nt = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        e10, e11, e12 = t0 / nt, t1 / nt, t2 / nt
        e20, e21, e22 = u1 * e12 - u2 * e11, u2 * e10 - u0 * e12, u0 * e11 - u1 * e10
        lo, hi = nv, 0  # the first and past the last joint moving either end
        for k in range(nv):
            sa, sc = support[ba, k], support[bc, k]
            if sa == 0.0 and sc == 0.0:
                y1[k] = 0.0
                y2[k] = 0.0
                continue
            lo, hi = min(lo, k), k + 1
            x0, x1, x2 = segment_column(jw, k, pts, a, c, sa, sc)
            y1[k] = e10 * x0 + e11 * x1 + e12 * x2
            y2[k] = e20 * x0 + e21 * x1 + e22 * x2
        # rows [lo, hi) over the columns [0, hi) (y is zero below lo): whole rows, which numba vectorizes (a
        # triangle's rows of varying length it did not: 1.6x slower)
        for i in range(lo, hi):
            p1, p2 = w * y1[i], w * y2[i]
            if p1 == 0.0 and p2 == 0.0:
                continue
            hr = h[i]
            for j in range(hi):
                hr[j] += p1 * y1[j] + p2 * y2[j]
        # weighted point gradients: +T u at the segment's end, −T u at its start, summed per body
        add_point_gradients(fb, pb, ba, bc, pts, a, c, t, u0, u1, u2)
    kmat = np.empty((nv, nv))
    _stiffness_from_body_sums(jw, support, ancestor, fb, pb, kmat)
    for i in range(nv):
        for j in range(nv):
            h[i, j] += kmat[i, j]


@njit(**_JIT)
def _muscle_partials(p, theta_dot, x, u, fresh, pos, a_th, tau_cols, jac):
    """Compliant, damped Millard2012 muscles (``Muscles.partials``) from the plan ``p``: ``∂τ/∂θ`` [N m/rad] added to
    ``a_th``, ``∂τ/∂s`` (activation [N m], fiber length [N m/m]) into ``tau_cols``' muscle columns and the muscle
    states' rows of ``jac`` (``∂ṡ/∂q`` through ``G``, ``∂ṡ/∂s`` [1/s]) at the rows and columns ``pos`` (the full
    state's index -> ``jac``'s, −1: not in ``jac``; ``tau_cols`` by the full index). Their ``∂ṡ/∂l̇_MT`` and
    ``∂F_T/∂l̇_MT`` are zero, so no ``θ̇`` terms. ``fresh``: the paths in ``p.length``, ``p.dl``, ``p.speed`` are this
    point's (the right-hand side just computed them), else computed here."""
    n = u.shape[0]
    nv = p.jw.shape[1]
    G = p.G
    nq = G.shape[1]
    a0 = p.a0
    a = x[a0:a0 + n]
    lm = x[a0 + n:a0 + 2 * n]
    length, dl, speed, runs, m_runs = p.length, p.dl, p.speed, p.runs, p.m_runs
    if not fresh:
        path_kernel_sparse(p.rot, p.org, p.jac, p.point_body, p.point_local, p.seg_from, p.seg_to, p.seg_muscle,
                           p.seg_runs, m_runs, runs, theta_dot, length, dl, speed)
    out, _ = evaluate_millard(length, speed, a, lm, True, p.any_undamped, True, p.coef, p.breaks, p.ends, p.index,
                              p.P)
    rate = activation_rate(u, a, p.tau_a, p.tau_d, p.amin)
    # Σ_e T_e ∂²l_e/∂θ² + dlᵀ diag(∂T/∂l) dl, subtracted
    h = np.zeros((nv, nv))
    _segment_hessian(p.rot, p.org, p.jw, p.support, p.ancestor, p.point_body, p.point_local, p.seg_from, p.seg_to,
                     p.seg_muscle, out[0], h)
    cols = np.empty(nv, np.int64)
    for e in range(n):
        nc = 0
        for r in range(m_runs[e, 0], m_runs[e, 1]):
            for k in range(runs[r, 0], runs[r, 1]):
                cols[nc] = k
                nc += 1
        kl = out[20, e]
        for i in range(nc):
            ki = kl * dl[e, cols[i]]
            for j in range(nc):
                h[cols[i], cols[j]] += ki * dl[e, cols[j]]
        ca, cl = out[22, e], out[19, e]
        ra, rl = a0 + e, a0 + n + e
        live_a = pos[ra] >= 0
        for i in range(nc):
            k = cols[i]
            if live_a:
                tau_cols[k, ra] = -dl[e, k] * ca
            tau_cols[k, rl] = -dl[e, k] * cl
        pa, pl = pos[ra], pos[rl]
        if pa >= 0:
            jac[pa, pa] = rate[1, e]
        if pl >= 0:
            if pa >= 0:
                jac[pl, pa] = out[18, e]
            jac[pl, pl] = out[15, e]
            kv = out[16, e]
            for c in range(nq):
                s_ = 0.0
                for i in range(nc):
                    k = cols[i]
                    s_ += (kv * dl[e, k]) * G[k, c]
                jac[pl, pos[c]] = s_
    for i in range(nv):
        for j in range(nv):
            a_th[i, j] -= h[i, j]


@njit(**_JIT)
def jacobian_kernel(p, x, theta_dot, u, mr, jac, prepared, fresh, pos):
    """``∂ẋ/∂x`` into ``jac`` [state units / s per state unit] at the state ``x`` (n,), joint rates ``theta_dot``
    [rad/s], excitation ``u`` [-] and reduced mass matrix ``mr``, the kinematics and the compiled terms' arrays read
    from the plan ``p`` (:class:`headneck.dynamics._compiled_rhs.RhsPlan`: the snapshot's buffers, which hold this
    point's kinematics; the point forces ``p.p_force`` set for this time) (numpy twin:
    :meth:`headneck.dynamics.HeadNeckSystem.jacobian_generic`). ``pos`` (n,): each state's row and column in ``jac``
    (−1: left out, e.g. the constant states of :mod:`headneck.dynamics.reduction`; those columns are not formed).

    ``a_th``, ``a_thd`` (nv, nv) are the plan's ``p.a_th``, ``p.a_thd``, ``tau_cols`` (nv, n) its ``p.tau_cols``. With
    ``prepared`` False they are set here: ``−∂ID/∂θ``, ``−∂ID/∂θ̇`` from Pinocchio's RNEA derivatives in its Data
    (``p.dtau_dq``, ``p.dtau_dv``, the uniform fields applied, i.e. gravity's partials included) and zero, and
    ``jac`` is zeroed here (it may come uninitialized). With ``prepared`` True the caller has set them and added the
    other contributors' ``∂τ/∂θ``, ``∂τ/∂θ̇``, their ``∂τ/∂s`` columns into ``tau_cols`` and their state rows into
    ``jac`` (``pos`` then the identity). Adds the compiled terms (muscles: :func:`_muscle_partials`, with ``fresh``;
    bushings if ``p.b_row >= 0``; the point forces ``p_force`` [N] at ``p_local`` [m] on ``p_body``), then
    ``∂q̇/∂q̇ = I`` and ``∂q̈/∂x = M_r⁻¹ Gᵀ ∂(τ − ID)/∂x`` (Cholesky of ``mr``). Returns False when ``M_r`` is not
    positive definite."""
    rot, org, jw, support, ancestor, G = p.rot, p.org, p.jw, p.support, p.ancestor, p.G
    point_forces(p)
    p_body, p_local, p_force = p.p_body, p.p_local, p.p_force
    a_th, a_thd, tau_cols = p.a_th, p.a_thd, p.tau_cols
    nv = jw.shape[1]
    nq = G.shape[1]
    n = x.shape[0]
    if not prepared:
        dq, dv = p.dtau_dq, p.dtau_dv
        for i in range(nv):
            for j in range(nv):
                a_th[i, j] = -dq[i, j]
                a_thd[i, j] = -dv[i, j]
        tau_cols[:, :] = 0.0
        jac[:, :] = 0.0
    _muscle_partials(p, theta_dot, x, u, fresh, pos, a_th, tau_cols, jac)
    nb = support.shape[0]
    if p.b_row >= 0:
        bth = np.empty((nv, nv))
        bthd = np.empty((nv, nv))
        bushing_partials_kernel(rot, jw, support, ancestor, p.b1, p.b2, p.b_act, p.b_nact, p.bk, p.bd, theta_dot, bth,
                                bthd)
        for i in range(nv):
            for j in range(nv):
                a_th[i, j] += bth[i, j]
                a_thd[i, j] += bthd[i, j]
    kp = np.empty((nv, nv))
    pts = np.empty((1, 3))
    frc = np.empty((1, 3))
    bod = np.empty(1, np.intp)
    for r in range(p_body.shape[0]):
        if p_force[r, 0] == 0.0 and p_force[r, 1] == 0.0 and p_force[r, 2] == 0.0:
            continue
        b = p_body[r]
        bod[0] = b
        for i in range(3):
            pts[0, i] = (rot[b, i, 0] * p_local[r, 0] + rot[b, i, 1] * p_local[r, 1] + rot[b, i, 2] * p_local[r, 2]
                         + org[b, i])
            frc[0, i] = p_force[r, i]
        point_stiffness_kernel(jw, support, ancestor, bod, pts, frc, np.empty((nb, 3)), np.empty((nb, 3, 3)), kp)
        for i in range(nv):
            for j in range(nv):
                a_th[i, j] += kp[i, j]
    g_ptr, g_rows = p.g_ptr, p.g_rows
    for k in range(nv):
        for c in range(nq):
            s0 = 0.0
            s1 = 0.0
            for ig in range(g_ptr[c], g_ptr[c + 1]):
                m = g_rows[ig]
                g = G[m, c]
                s0 += a_th[k, m] * g
                s1 += a_thd[k, m] * g
            tau_cols[k, c] = s0
            tau_cols[k, nq + c] = s1
    for i in range(nq):
        jac[pos[i], pos[nq + i]] = 1.0
    # Cholesky M_r = L Lᵀ, then L Lᵀ X = Gᵀ tau_cols into the q̈ rows
    L = np.zeros((nq, nq))
    if not cholesky(mr, L):
        return False
    # Gᵀ tau_cols over its kept non-zero columns (the activations' are zero for compliant tendons), one row of r per
    # column, then the RHS's own two triangular solves (cholesky_solve) on each
    live = np.empty(n, np.intp)
    nl = 0
    for col in range(n):
        if pos[col] < 0:
            continue
        for m in range(nv):
            if tau_cols[m, col] != 0.0:
                live[nl] = col
                nl += 1
                break
    r = np.zeros((nl, nq))
    for i in range(nq):
        for ig in range(g_ptr[i], g_ptr[i + 1]):
            m = g_rows[ig]
            g = G[m, i]
            for k in range(nl):
                r[k, i] += g * tau_cols[m, live[k]]
    for k in range(nl):
        cholesky_solve(L, r[k], r[k])
        c = pos[live[k]]
        for i in range(nq):
            jac[pos[nq + i], c] = r[k, i]
    return True
