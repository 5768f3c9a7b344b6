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

import numpy as np
from numba import njit

from ..muscles._numba_bezier import _JIT
from ..muscles._numba import activation_rate, evaluate_millard
from ._compiled import (bushing_partials_kernel, cholesky, cholesky_solve, line_partials_kernel, path_kernel,
                        point_stiffness_kernel)
from ._compiled_rhs import point_forces


@njit(**_JIT)
def _muscle_partials(rot, org, jac_b, jw, support, ancestor, theta_dot, x, a0, point_body, point_local, seg_from,
                     seg_to, seg_muscle, u, any_undamped, coef, breaks, ends, index, P, tau_a, tau_d, amin, G,
                     a_th, tau_cols, jac):
    """Compliant, damped Millard2012 muscles (``Muscles.partials``): ``∂τ/∂θ`` [N m/rad] added to ``a_th``,
    ``∂τ/∂s`` (activation [N m], fiber length [N m/m]) into ``tau_cols``' muscle columns and the muscle states'
    rows of ``jac`` (``∂ṡ/∂q`` through ``G``, ``∂ṡ/∂s`` [1/s]). Their ``∂ṡ/∂l̇_MT`` and ``∂F_T/∂l̇_MT`` are
    zero, so no ``θ̇`` terms."""
    n = u.shape[0]
    nv = jw.shape[1]
    nq = G.shape[1]
    a = x[a0:a0 + n]
    lm = x[a0 + n:a0 + 2 * n]
    length = np.empty(n)
    speed = np.empty(n)
    dl_path = np.empty((n, nv))
    path_kernel(rot, org, jac_b, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot, length, dl_path,
                speed)
    out, _ = evaluate_millard(length, speed, a, lm, True, any_undamped, True, coef, breaks, ends, index, P)
    rate = activation_rate(u, a, tau_a, tau_d, amin)
    npts, nseg, nb = point_body.shape[0], seg_from.shape[0], support.shape[0]
    pts = np.empty((npts, 3))
    dl = np.empty((n, nv))
    dmat = np.empty((3 * nseg, nv))
    du = np.empty((nseg, nv))
    seg_w = np.empty(nseg)
    kmat = np.empty((nv, nv))
    tension = out[0].copy()
    line_partials_kernel(rot, org, jw, support, ancestor, point_body, point_local, seg_from, seg_to, seg_muscle,
                         tension, pts, dl, dmat, du, seg_w, np.empty((nb, 3)), np.empty((nb, 3, 3)), kmat)
    # Σ_e T_e ∂²l_e/∂θ² = Σ_s w_s (D_sᵀ D_s − (uᵀD_s)ᵀ(uᵀD_s)) + K, then + dlᵀ diag(∂T/∂l) dl; all subtracted
    h = np.zeros((nv, nv))  # the upper triangle (symmetric), rows with a non-zero entry only
    for s in range(nseg):
        w = seg_w[s]
        r0, r1, r2 = 3 * s, 3 * s + 1, 3 * s + 2
        end = nv  # past the segment's last non-zero column (the terms beyond it are zero)
        while end > 0 and dmat[r0, end - 1] == 0.0 and dmat[r1, end - 1] == 0.0 and dmat[r2, end - 1] == 0.0:
            end -= 1
        for i in range(end):
            x0, x1, x2, g = dmat[r0, i] * w, dmat[r1, i] * w, dmat[r2, i] * w, du[s, i] * w
            if x0 == 0.0 and x1 == 0.0 and x2 == 0.0 and g == 0.0:
                continue
            for j in range(i, end):
                h[i, j] += x0 * dmat[r0, j] + x1 * dmat[r1, j] + x2 * dmat[r2, j] - g * du[s, j]
    for e in range(n):
        kl = out[20, e]
        if kl == 0.0:
            continue
        end = nv
        while end > 0 and dl[e, end - 1] == 0.0:
            end -= 1
        for i in range(end):
            ki = kl * dl[e, i]
            if ki == 0.0:
                continue
            for j in range(i, end):
                h[i, j] += ki * dl[e, j]
    for i in range(nv):
        for j in range(i, nv):
            hij = h[i, j]
            a_th[i, j] -= hij + kmat[i, j]
            if j != i:
                a_th[j, i] -= hij + kmat[j, i]
    for e in range(n):
        ca, cl = out[22, e], out[19, e]
        for k in range(nv):
            tau_cols[k, a0 + e] = -dl[e, k] * ca
            tau_cols[k, a0 + n + e] = -dl[e, k] * cl
        ra, rl = a0 + e, a0 + n + e
        jac[ra, ra] = rate[1, e]
        jac[rl, ra] = out[18, e]
        jac[rl, rl] = out[15, e]
        kv = out[16, e]
        for c in range(nq):
            s_ = 0.0
            for k in range(nv):
                s_ += (kv * dl[e, k]) * G[k, c]
            jac[rl, c] = s_


@njit(**_JIT)
def jacobian_kernel(p, x, theta_dot, u, mr, jac, prepared):
    """``∂ẋ/∂x`` into ``jac`` (n, n) [state units / s per state unit] at the state ``x``, joint rates ``theta_dot``
    [rad/s], excitation ``u`` [-] and reduced mass matrix ``mr``, the kinematics and the compiled terms' arrays read
    from the plan ``p`` (:class:`headneck.dynamics._compiled_rhs.RhsPlan`: the snapshot's buffers, which hold this
    point's kinematics; the point forces ``p.p_force`` set for this time) (numpy twin:
    :meth:`headneck.dynamics.HeadNeckSystem.jacobian_generic`).

    ``a_th``, ``a_thd`` (nv, nv) are the plan's ``p.a_th``, ``p.a_thd``, ``tau_cols`` (nv, n) its ``p.tau_cols``. With
    ``prepared`` False they are set here: ``−∂ID/∂θ``, ``−∂ID/∂θ̇`` from Pinocchio's RNEA derivatives in its Data
    (``p.dtau_dq``, ``p.dtau_dv``, the uniform fields applied, i.e. gravity's partials included) and zero, and
    ``jac`` is zeroed here (it may come uninitialized). With ``prepared`` True the caller has set them and added the other contributors'
    ``∂τ/∂θ``, ``∂τ/∂θ̇``, their ``∂τ/∂s`` columns into ``tau_cols`` and their state rows into ``jac``. Adds
    the compiled terms (muscles: :func:`_muscle_partials`; bushings if ``p.b_row >= 0``; the point forces ``p_force``
    [N] at ``p_local`` [m] on ``p_body``), then ``∂q̇/∂q̇ = I`` and ``∂q̈/∂x = M_r⁻¹ Gᵀ ∂(τ − ID)/∂x`` (Cholesky
    of ``mr``). Returns False when ``M_r`` is not positive definite."""
    rot, org, jac_b, jw, support, ancestor, G = p.rot, p.org, p.jac, p.jw, p.support, p.ancestor, p.G
    point_forces(p)
    p_body, p_local, p_force = p.p_body, p.p_local, p.p_force
    a_th, a_thd, tau_cols = p.a_th, p.a_thd, p.tau_cols
    nv = jw.shape[1]
    nq = G.shape[1]
    n = jac.shape[0]
    if not prepared:
        dq, dv = p.dtau_dq, p.dtau_dv
        for i in range(nv):
            for j in range(nv):
                a_th[i, j] = -dq[i, j]
                a_thd[i, j] = -dv[i, j]
        tau_cols[:, :] = 0.0
        jac[:, :] = 0.0
    _muscle_partials(rot, org, jac_b, jw, support, ancestor, theta_dot, x, p.a0, p.point_body, p.point_local,
                     p.seg_from, p.seg_to, p.seg_muscle, u, p.any_undamped, p.coef, p.breaks, p.ends, p.index, p.P,
                     p.tau_a, p.tau_d, p.amin, G, a_th, tau_cols, jac)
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
    for k in range(nv):
        for c in range(nq):
            s0 = 0.0
            s1 = 0.0
            for m in range(nv):
                g = G[m, c]
                if g != 0.0:
                    s0 += a_th[k, m] * g
                    s1 += a_thd[k, m] * g
            tau_cols[k, c] = s0
            tau_cols[k, nq + c] = s1
    for i in range(nq):
        jac[i, nq + i] = 1.0
    # Cholesky M_r = L Lᵀ, then L Lᵀ X = Gᵀ tau_cols into the q̈ rows
    L = np.zeros((nq, nq))
    if not cholesky(mr, L):
        return False
    # Gᵀ tau_cols over its non-zero columns (the activations' are zero for compliant tendons), one row of r per
    # column, then the RHS's own two triangular solves (cholesky_solve) on each
    live = np.empty(n, np.intp)
    nl = 0
    for col in range(n):
        for m in range(nv):
            if tau_cols[m, col] != 0.0:
                live[nl] = col
                nl += 1
                break
    r = np.zeros((nl, nq))
    for i in range(nq):
        for m in range(nv):
            g = G[m, i]
            if g != 0.0:
                for k in range(nl):
                    r[k, i] += g * tau_cols[m, live[k]]
    for k in range(nl):
        cholesky_solve(L, r[k], r[k])
        for i in range(nq):
            jac[nq + i, live[k]] = r[k, i]
    return True
