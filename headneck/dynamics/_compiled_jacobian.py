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
from ..muscles._numba import activation_rate, compliant_derivatives, evaluate_millard
from ._compiled import _stiffness_from_body_sums, bushing_partials_kernel, point_stiffness_kernel
from ._compiled_paths import add_point_gradients, body_points, path_kernel_ends, point_motion, segment
from ._compiled_rhs import point_forces
from ._compiled_solve import cholesky, cholesky_solve_rows, gram_row


@njit(**_JIT)
def _reduced_gram(G, g_ptr, g_rows, a, out):
    """``out`` = Gᵀ a G (nq, nq) over ``G``'s non-zeros (``g_rows[g_ptr[i]:g_ptr[i + 1]]``: column ``i``'s rows)."""
    nq = G.shape[1]
    for i in range(nq):
        gram_row(G, g_ptr, g_rows, a, i, 0, False, out[i])


@njit(**_JIT)
def _segment_hessian(p, tension, hr):
    """``Gᵀ (Σ_e T_e ∂²l_e/∂θ²) G`` [N m/rad] of the muscles' straight segments (muscle ``p.seg_muscle[s]`` with
    tension ``tension`` [N]) added to ``hr`` (nq, nq), the coordinates' Hessian (the Jacobian needs no other): per
    segment ``(T/l) (D_s G)ᵀ (I − u uᵀ) (D_s G)`` with ``D_s = J_p,to − J_p,from`` the point Jacobians (world frame),
    ``D_s G`` formed from each body's ``J_b G`` (J_p = J_v + ω × p, 3 x nq instead of 3 x nv) and ``I − u uᵀ`` as
    ``e_1 e_1ᵀ + e_2 e_2ᵀ`` (``e_1``, ``e_2`` orthonormal to ``u``), plus ``Gᵀ K(T g) G``, the fixed-force stiffness of
    the weighted point gradients (:func:`headneck.dynamics._compiled._stiffness_from_body_sums`). The same sums as
    :func:`headneck.dynamics._compiled.line_partials_kernel` and ``LinePaths._weighted_hessian_compiled`` (its
    twin :meth:`headneck.dynamics.partials.LinePaths.weighted_hessian`) projected on ``G``, to rounding."""
    jw, support, G, g_ptr, g_rows = p.jw, p.support, p.G, p.g_ptr, p.g_rows
    point_body, seg_from, seg_to, seg_muscle = p.point_body, p.seg_from, p.seg_to, p.seg_muscle
    nv = jw.shape[1]
    nq = G.shape[1]
    nb = support.shape[0]
    npts = point_body.shape[0]
    pts = np.empty((npts, 3))
    body_points(p.rot, p.org, point_body, p.point_local, np.empty((npts, 3)), pts)
    # each body's world joint Jacobian (at the ground origin) on its joints, times G: (nb, 6, nq)
    jr = np.zeros((nb, 6, nq))
    for c in range(nq):
        for ig in range(g_ptr[c], g_ptr[c + 1]):
            k = g_rows[ig]
            g = G[k, c]
            for b in range(nb):
                if support[b, k] != 0.0:
                    for i in range(6):
                        jr[b, i, c] += jw[i, k] * g
    fb = np.zeros((nb, 3))
    pb = np.zeros((nb, 3, 3))
    z1 = np.empty(nq)
    z2 = np.empty(nq)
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
        for j in range(nq):
            x0, x1, x2 = point_motion(jr[bc, 0, j], jr[bc, 1, j], jr[bc, 2, j], jr[bc, 3, j], jr[bc, 4, j],
                                      jr[bc, 5, j], pts[c, 0], pts[c, 1], pts[c, 2])
            y0, y1, y2 = point_motion(jr[ba, 0, j], jr[ba, 1, j], jr[ba, 2, j], jr[ba, 3, j], jr[ba, 4, j],
                                      jr[ba, 5, j], pts[a, 0], pts[a, 1], pts[a, 2])
            d0, d1, d2 = x0 - y0, x1 - y1, x2 - y2
            z1[j] = e10 * d0 + e11 * d1 + e12 * d2
            z2[j] = e20 * d0 + e21 * d1 + e22 * d2
        for i in range(nq):
            p1, p2 = w * z1[i], w * z2[i]
            for j in range(nq):
                hr[i, j] += p1 * z1[j] + p2 * z2[j]
        add_point_gradients(fb, pb, ba, bc, pts, a, c, t, u0, u1, u2)
    kmat = np.empty((nv, nv))
    _stiffness_from_body_sums(jw, support, p.ancestor, fb, pb, kmat)
    kr = np.empty((nq, nq))
    _reduced_gram(G, g_ptr, g_rows, kmat, kr)
    for i in range(nq):
        for j in range(nq):
            hr[i, j] += kr[i, j]


@njit(**_JIT)
def _fresh_block(p, n):
    """The muscles' evaluation block with its partial-derivative rows (23, n), from the evaluation block ``p.m_out``,
    ``p.m_clamped`` and work arrays ``p.m_w``, ``p.m_bw``, ``p.m_cw`` that the right-hand side at this point left in
    the plan (compliant muscles: evaluate_millard's own derivatives step instead of evaluating the muscles again)."""
    out = np.empty((23, n))
    m_out = p.m_out
    for r in range(m_out.shape[0]):
        for e in range(n):
            out[r, e] = m_out[r, e]
    compliant_derivatives(p.P, p.any_undamped, out, p.m_w, p.m_bw, p.m_cw, p.m_clamped)
    return out


@njit(**_JIT)
def _recomputed_block(p, theta_dot, x, n):
    """:func:`_fresh_block` computed at the state ``x`` [state units] and joint rates ``theta_dot`` [rad/s] (the paths
    into ``p.length`` [m], ``p.dl`` [m/rad], ``p.speed`` [m/s], then the compliant Millard2012 evaluation with its
    derivatives); ``n`` the number of muscles."""
    a0 = p.a0
    path_kernel_ends(p.rot, p.org, p.jac, p.point_body, p.point_local, p.seg_from, p.seg_to, p.seg_muscle, p.b_runs,
                     p.a_runs, p.end_runs, p.m_runs, p.runs, theta_dot, p.length, p.dl, p.speed, p.path_off,
                     p.path_pts)
    out, _ = evaluate_millard(p.length, p.speed, x[a0:a0 + n], x[a0 + n:a0 + 2 * n], True, p.any_undamped, True,
                              p.coef, p.breaks, p.ends, p.index, p.P)
    return out


@njit(**_JIT)
def _muscle_partials(p, out, x, u, pos, hr, rcols, jac):
    """Compliant, damped Millard2012 muscles (``Muscles.partials``) from the plan ``p``, in the coordinates (the
    Jacobian needs nothing else): ``Gᵀ (∂τ/∂θ) G`` [N m/rad] subtracted from ``hr`` (nq, nq) as its Hessian part
    (``hr`` += ``Gᵀ (Σ T ∂²l/∂θ² + dlᵀ diag(∂T/∂l) dl) G``), ``Gᵀ ∂τ/∂s`` (activation [N m], fiber length [N m/m])
    into the muscle states' rows of ``rcols`` (n, nq), and the muscle states' rows of ``jac`` (``∂ṡ/∂q`` through
    ``G``, ``∂ṡ/∂s`` [1/s]) at the rows and columns ``pos`` (the full state's index -> ``jac``'s, −1: not in
    ``jac``). Their ``∂ṡ/∂l̇_MT`` and ``∂F_T/∂l̇_MT`` are zero, so no ``θ̇`` terms. ``out``: the evaluation block
    with its derivative rows at this point (:func:`_fresh_block` or :func:`_recomputed_block`; the paths in
    ``p.length``, ``p.dl``, ``p.speed`` this point's)."""
    n = u.shape[0]
    G, g_ptr, g_rows = p.G, p.g_ptr, p.g_rows
    nq = G.shape[1]
    a0 = p.a0
    a = x[a0:a0 + n]
    dl = p.dl
    rate = activation_rate(u, a, p.tau_a, p.tau_d, p.amin)
    _segment_hessian(p, out[0], hr)
    dlr = np.empty(nq)
    for e in range(n):
        # Gᵀ ∂l_e/∂θ
        for c in range(nq):
            s_ = 0.0
            for ig in range(g_ptr[c], g_ptr[c + 1]):
                k = g_rows[ig]
                s_ += dl[e, k] * G[k, c]
            dlr[c] = s_
        kl = out[20, e]
        for i in range(nq):
            ki = kl * dlr[i]
            for j in range(nq):
                hr[i, j] += ki * dlr[j]
        ca, cl = out[22, e], out[19, e]
        ra, rl = a0 + e, a0 + n + e
        pa, pl = pos[ra], pos[rl]
        for i in range(nq):
            if pa >= 0:
                rcols[ra, i] = -dlr[i] * ca
            rcols[rl, i] = -dlr[i] * cl
        if pa >= 0:
            jac[pa, pa] = rate[1, e]
        if pl >= 0:
            if pa >= 0:
                jac[pl, pa] = out[18, e]
            jac[pl, pl] = out[15, e]
            kv = out[16, e]
            for c in range(nq):
                jac[pl, pos[c]] = kv * dlr[c]


@njit(**_JIT)
def jacobian_kernel_fresh(p, x, theta_dot, u, mr, jac, pos):
    """:func:`jacobian_kernel` with ``prepared`` False and ``fresh`` True (the right-hand side just ran at this point:
    the system's direct Jacobian), the same numbers; without the muscles' evaluation of a point not fresh, its machine
    code about half of :func:`jacobian_kernel`'s, which a process loads from numba's cache at its first Jacobian."""
    return _jacobian_of(p, x, theta_dot, u, mr, jac, False, pos, _fresh_block(p, u.shape[0]))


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
    (``p.dtau_dq``, ``p.dtau_dv``, the uniform fields applied, i.e. gravity's partials included), ``tau_cols`` is not
    read, and ``jac`` is zeroed here (it may come uninitialized). With ``prepared`` True the caller has set them and added the
    other contributors' ``∂τ/∂θ``, ``∂τ/∂θ̇``, their ``∂τ/∂s`` columns into ``tau_cols`` and their state rows into
    ``jac`` (``pos`` then the identity). Adds the compiled terms (muscles: :func:`_muscle_partials`;
    bushings if ``p.b_row >= 0``; the point forces ``p_force`` [N] at ``p_local`` [m] on ``p_body``), then
    ``∂q̇/∂q̇ = I`` and ``∂q̈/∂x = M_r⁻¹ Gᵀ ∂(τ − ID)/∂x`` (Cholesky of ``mr``). Returns False when ``M_r`` is not
    positive definite. ``fresh``: the paths and the muscles' evaluation in the plan are this point's (the right-hand
    side just ran here: :func:`_fresh_block`), else computed here (:func:`_recomputed_block`)."""
    n = u.shape[0]
    out = _fresh_block(p, n) if fresh else _recomputed_block(p, theta_dot, x, n)
    return _jacobian_of(p, x, theta_dot, u, mr, jac, prepared, pos, out)


@njit(**_JIT)
def _jacobian_of(p, x, theta_dot, u, mr, jac, prepared, pos, out):
    """:func:`jacobian_kernel` with the muscles' evaluation block and its derivative rows ``out`` (23, n) given."""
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
        jac[:, :] = 0.0
    hr = np.zeros((nq, nq))  # the muscles' Hessian part, Gᵀ (−∂τ/∂θ) G
    rcols = np.zeros((n, nq))  # per state (full index): Gᵀ ∂(τ − ID)/∂x, the reduced solve's right-hand sides
    _muscle_partials(p, out, x, u, pos, hr, rcols, jac)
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
    ar = np.empty((nq, nq))
    _reduced_gram(G, g_ptr, g_rows, a_th, ar)
    for c in range(nq):
        for i in range(nq):
            rcols[c, i] = ar[i, c] - hr[i, c]
    _reduced_gram(G, g_ptr, g_rows, a_thd, ar)
    for c in range(nq):
        for i in range(nq):
            rcols[nq + c, i] = ar[i, c]
    if prepared:  # the other contributors' ∂τ/∂s columns
        for col in range(2 * nq, n):
            if pos[col] < 0:
                continue
            for i in range(nq):
                s_ = 0.0
                for ig in range(g_ptr[i], g_ptr[i + 1]):
                    m = g_rows[ig]
                    s_ += G[m, i] * tau_cols[m, col]
                rcols[col, i] += s_
    for i in range(nq):
        jac[pos[i], pos[nq + i]] = 1.0
    # Cholesky M_r = L Lᵀ, then L Lᵀ X = rcols[col] for every kept non-zero column: the RHS's own two triangular
    # solves (cholesky_solve_rows: cholesky_solve's) into the q̈ rows (the activations' columns are zero for compliant
    # tendons)
    L = np.zeros((nq, nq))
    if not cholesky(mr, L):
        return False
    kept = np.empty(n, np.intp)  # the kept columns, then those solved (a zero column's q̈ rows are left as they are)
    nk = 0
    for col in range(n):
        if pos[col] >= 0:
            kept[nk] = col
            nk += 1
    nk = cholesky_solve_rows(L, rcols, kept, nk, True)
    for t in range(nk):
        col = kept[t]
        c = pos[col]
        for i in range(nq):
            jac[pos[nq + i], c] = rcols[col, i]
    return True
