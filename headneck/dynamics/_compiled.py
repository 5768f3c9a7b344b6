"""The numba-compiled kernels behind :mod:`headneck.dynamics.kernels` (imported only when numba is available).

Module-level functions so that numba caches them on disk and they can call each other (the fused
muscle kernel calls the path kernel and the Millard kernels of :mod:`headneck.muscles._numba`). The
three kernels that need segment geometry (:func:`path_kernel`, :func:`line_partials_kernel`,
:func:`muscle_block_kernel`) take it from the one compiled form in :mod:`headneck.dynamics._compiled_paths`,
and the bushing law (:func:`bushing_kernel`, :func:`bushing_partials_kernel`) from
:mod:`headneck.dynamics._compiled_bushing`.
"""

import math

import numpy as np
from numba import njit

from ..muscles._numba_bezier import _JIT
from ..muscles._numba import (N_VALUES, activation_rate_into, evaluate_millard, evaluate_millard_into,
                              millard_workspace)
from ._compiled_bushing import bushing_moment_core, deflection as _deflection, n_xyz as _n_xyz
from ._compiled_paths import (add_point_gradients, body_points, path_kernel_sparse, point_motion, segment,
                              segment_column)
from ._compiled_tendon import block_tendon_lanes, tendon_lanes_workspace
from ._compiled_solve import _reduced_solve, cholesky, cholesky_solve, gram_row  # noqa: F401 (moved there)


@njit(**_JIT)
def jac_kernel(jw, org, support, jac):
    nb = org.shape[0]
    nv = jw.shape[1]
    for b in range(nb):
        ox, oy, oz = org[b, 0], org[b, 1], org[b, 2]
        for k in range(nv):
            s = support[b, k]
            wx, wy, wz = jw[3, k], jw[4, k], jw[5, k]
            jac[b, 0, k] = (jw[0, k] + wy * oz - wz * oy) * s
            jac[b, 1, k] = (jw[1, k] + wz * ox - wx * oz) * s
            jac[b, 2, k] = (jw[2, k] + wx * oy - wy * ox) * s
            jac[b, 3, k] = wx * s
            jac[b, 4, k] = wy * s
            jac[b, 5, k] = wz * s


@njit(**_JIT)
def placements_kernel(hom, moving, rot, org, jw, support, jac):
    """The moving bodies' rotations and origins from their 4 × 4 placements ``hom`` into ``rot``, ``org``
    (rows ``moving``), then :func:`jac_kernel`."""
    for k in range(moving.shape[0]):
        b = moving[k]
        for i in range(3):
            rot[b, i, 0] = hom[k, i, 0]
            rot[b, i, 1] = hom[k, i, 1]
            rot[b, i, 2] = hom[k, i, 2]
            org[b, i] = hom[k, i, 3]
    jac_kernel(jw, org, support, jac)


@njit(**_JIT)
def frame_placements_kernel(view, frames, moving, rot, org, jw, support, jac):
    """The moving bodies' rotations [-] and origins [m] read from Pinocchio's frame placements ``view``
    (n_frames, 12): per frame its rotation column-major then its translation [m] (``frames[k]`` the frame of
    body ``moving[k]``), into ``rot``, ``org`` (ground frame), then :func:`jac_kernel` (``jac``: the bodies'
    world Jacobians [m/rad, -] from the joints' ``jw``)."""
    for k in range(moving.shape[0]):
        b = moving[k]
        f = frames[k]
        for i in range(3):
            rot[b, i, 0] = view[f, i]
            rot[b, i, 1] = view[f, 3 + i]
            rot[b, i, 2] = view[f, 6 + i]
            org[b, i] = view[f, 9 + i]
    jac_kernel(jw, org, support, jac)


@njit(**_JIT)
def bushing_kernel(rot, jac, b1, b2, k, d, theta_dot, tau, cos_b):
    """The bushings' generalized forces ``J_ω,relᵀ R_2 Nᵀ f`` [N m] into ``tau`` and each bushing's
    cos of the middle deflection angle into ``cos_b`` (the law: :func:`bushing_moment_core`), over every joint
    (:func:`bushing_kernel_on`)."""
    nv = jac.shape[2]
    act = np.empty((b1.shape[0], nv), np.int64)
    for i in range(b1.shape[0]):
        for k_ in range(nv):
            act[i, k_] = k_
    bushing_kernel_on(rot, jac, b1, b2, act, np.full(b1.shape[0], nv), k, d, theta_dot, tau, cos_b)


@njit(**_JIT)
def bushing_kernel_on(rot, jac, b1, b2, act, n_act, k, d, theta_dot, tau, cos_b):
    """:func:`bushing_kernel` over each bushing's joints ``act[i, :n_act[i]]`` (ascending; those moving one of its
    frames and not the other, :func:`headneck.dynamics.kernels.relative_joints`): on the others both bodies' angular
    Jacobian columns are the same numbers, so their differences, which every term here multiplies, are exact zeros
    (the same results to the bit)."""
    nv = jac.shape[2]
    for k_ in range(nv):
        tau[k_] = 0.0
    for i in range(b1.shape[0]):
        p, c = b1[i], b2[i]
        # relative angular velocity in ground (each component summed over the joints in order)
        w0 = 0.0
        w1 = 0.0
        w2 = 0.0
        for j in range(n_act[i]):
            k_ = act[i, j]
            td = theta_dot[k_]
            w0 += (jac[c, 3, k_] - jac[p, 3, k_]) * td
            w1 += (jac[c, 4, k_] - jac[p, 4, k_]) * td
            w2 += (jac[c, 5, k_] - jac[p, 5, k_]) * td
        cos_b[i], gx, gy, gz = bushing_moment_core(rot, p, c, w0, w1, w2, k, d, i)
        for j in range(n_act[i]):
            k_ = act[i, j]
            tau[k_] += ((jac[c, 3, k_] - jac[p, 3, k_]) * gx + (jac[c, 4, k_] - jac[p, 4, k_]) * gy
                        + (jac[c, 5, k_] - jac[p, 5, k_]) * gz)


@njit(**_JIT)
def path_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
           length, dl, speed):
    """MTU lengths ``length`` [m], ``dl`` = ∂l/∂θ [m/rad] (u·(J_p,b − J_p,a) summed over each muscle's segments,
    J_p = J_v + ω × r with the LOCAL_WORLD_ALIGNED body Jacobians and r the point's offset, projected on u before
    the loop over joints: u·J_v + (r × u)·ω) and speeds ``speed`` = dl θ̇ [m/s], over every joint
    (:func:`headneck.dynamics._compiled_paths.path_kernel_sparse` on all columns)."""
    runs = np.empty((1, 2), np.uint64)  # one run of every joint, for each segment and muscle
    runs[0, 0], runs[0, 1] = 0, jac.shape[2]
    seg_runs = np.zeros((seg_from.shape[0], 2), np.int64)
    m_runs = np.zeros((length.shape[0], 2), np.int64)
    seg_runs[:, 1] = 1
    m_runs[:, 1] = 1
    path_kernel_sparse(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, seg_runs, m_runs, runs,
                       theta_dot, length, dl, speed)


@njit(**_JIT)
def muscle_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                  a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a, tau_d, amin,
                  length, dl, speed, tau, xdot):
    """Path geometry, Millard2012 evaluation, Eq. (3) and ``τ = −(∂l/∂θ)ᵀ F_T`` in one call.

    Returns the evaluation block and clamped flags of :func:`evaluate_millard`; fills ``length``,
    ``dl``, ``speed`` (as :func:`path_kernel`), ``tau`` (nv,) [N m] and ``xdot`` ([ȧ, l̇_M]).
    """
    path_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                length, dl, speed)
    return muscle_forces_kernel(length, dl, speed, a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P,
                                tau_a, tau_d, amin, tau, xdot)


@njit(**_JIT)
def muscle_forces_kernel(length, dl, speed, a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a,
                         tau_d, amin, tau, xdot):
    """:func:`muscle_kernel` after the paths (MTU lengths ``length`` [m], ``dl`` = ∂l/∂θ [m/rad], speeds ``speed``
    [m/s]): the Millard2012 evaluation, Eq. (3), ``tau`` = −(∂l/∂θ)ᵀ F_T [N m] and ``xdot`` ([ȧ, l̇_M])."""
    n = a.shape[0]
    out = np.empty((N_VALUES, n))
    clamped = np.empty(n, np.bool_)
    muscle_forces_into(length, dl, speed, a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a,
                       tau_d, amin, tau, xdot, out, clamped, millard_workspace(n))
    return out, clamped


@njit(**_JIT)
def muscle_forces_into(length, dl, speed, a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a,
                       tau_d, amin, tau, xdot, out, clamped, work):
    """:func:`muscle_forces_kernel` with its evaluation block written into ``out`` (15, n) and ``clamped`` (n,) and the
    Millard2012 work arrays ``work`` given (the tuple of :func:`headneck.muscles._numba.millard_workspace`, for
    :func:`headneck.muscles._numba.evaluate_millard_into`; the compiled right-hand side keeps them in its plan, so that
    its Jacobian reads them)."""
    n = a.shape[0]
    nv = tau.shape[0]
    w, bw, cw, cids, cs_w, cs_i, vs_w, vs_i = work
    evaluate_millard_into(length, speed, a, lm if compliant else length, compliant, any_undamped, False, coef, breaks,
                          ends, index, P, out, clamped, w, bw, cw, cids, cs_w, cs_i, vs_w, vs_i)
    rate = w[17:19]  # rows evaluate_millard_into leaves free (millard_workspace)
    activation_rate_into(u, a, tau_a, tau_d, amin, rate)
    for k in range(nv):
        tau[k] = 0.0
    for m in range(n):
        f = out[0, m]
        for k in range(nv):
            tau[k] -= dl[m, k] * f
        xdot[m] = rate[0, m]
        if compliant:
            xdot[n + m] = out[1, m]


@njit(**_JIT)
def bushing_partials_kernel(rot, jw, support, ancestor, b1, b2, act, n_act, k, d, theta_dot, tau_th, tau_thd):
    """:meth:`headneck.forces.bushings.Bushings.partials` (its numpy twin), each bushing on its own joints.

    A bushing's ``B = ∂q_b/∂θ`` is non-zero only on the joints that move one of its frames and not
    the other (``act[i, :n_act[i]]``: ``m = s2 − s1 ≠ 0``), and so are all the terms of its partials,
    so each bushing adds an ``n_act × n_act`` block to ``tau_th`` [N m/rad] and ``tau_thd`` [N m s/rad]
    (both zeroed here).
    """
    nv = tau_th.shape[0]
    for i in range(nv):
        for j in range(nv):
            tau_th[i, j] = 0.0
            tau_thd[i, j] = 0.0
    na_max = act.shape[1]
    c = np.empty((3, na_max))
    bm = np.empty((3, na_max))
    qbm = np.empty((3, na_max))
    dbv = np.empty((3, na_max))
    df = np.empty((3, na_max))
    e = np.empty((na_max, na_max))
    om = np.empty((3, na_max))
    mm = np.empty(na_max)
    nmat = np.zeros((3, 3))
    dn = np.zeros((3, 3, 3))
    q = np.empty((3, 3))
    rw = np.empty((3, 3))
    for ib in range(b1.shape[0]):
        p, ch = b1[ib], b2[ib]
        na = n_act[ib]
        qb0, qb1, qb2 = _deflection(rot, p, ch)
        cb, sb, cc, sc = math.cos(qb1), math.sin(qb1), math.cos(qb2), math.sin(qb2)
        nmat[0, 0], nmat[0, 1], nmat[1, 0], nmat[1, 1], nmat[2, 0], nmat[2, 1] = _n_xyz(cb, sb, cc, sc)
        nmat[0, 2], nmat[1, 2], nmat[2, 2] = 0.0, 0.0, 1.0
        # ∂N/∂q_b (last axis: a, b, c; N does not depend on a)
        dn[0, 0, 1], dn[0, 1, 1] = cc * sb / (cb * cb), -sc * sb / (cb * cb)
        dn[2, 0, 1], dn[2, 1, 1] = -cc / (cb * cb), sc / (cb * cb)
        dn[0, 0, 2], dn[0, 1, 2] = -sc / cb, -cc / cb
        dn[1, 0, 2], dn[1, 1, 2] = cc, -sc
        dn[2, 0, 2], dn[2, 1, 2] = sb * sc / cb, sb * cc / cb
        # C = R2ᵀ J_ω,rel on the active joints, B = N C, w = C θ̇
        w0 = w1 = w2 = 0.0
        for a_ in range(na):
            kk = act[ib, a_]
            mm[a_] = support[ch, kk] - support[p, kk]
            for l in range(3):
                om[l, a_] = jw[3 + l, kk]
            for l in range(3):
                c[l, a_] = (rot[ch, 0, l] * om[0, a_] + rot[ch, 1, l] * om[1, a_] + rot[ch, 2, l] * om[2, a_]) * mm[a_]
            w0 += c[0, a_] * theta_dot[kk]
            w1 += c[1, a_] * theta_dot[kk]
            w2 += c[2, a_] * theta_dot[kk]
        for a_ in range(na):
            for l in range(3):
                bm[l, a_] = nmat[l, 0] * c[0, a_] + nmat[l, 1] * c[1, a_] + nmat[l, 2] * c[2, a_]
        f0 = -k[ib, 0] * qb0 - d[ib, 0] * (nmat[0, 0] * w0 + nmat[0, 1] * w1 + nmat[0, 2] * w2)
        f1 = -k[ib, 1] * qb1 - d[ib, 1] * (nmat[1, 0] * w0 + nmat[1, 1] * w1 + nmat[1, 2] * w2)
        f2 = -k[ib, 2] * qb2 - d[ib, 2] * (nmat[2, 0] * w0 + nmat[2, 1] * w1 + nmat[2, 2] * w2)
        # Q_lm = Σ_k f_k ∂N_kl/∂q_b,m; Rw_km = Σ_l ∂N_kl/∂q_b,m w_l
        for l in range(3):
            for m_ in range(3):
                q[l, m_] = f0 * dn[0, l, m_] + f1 * dn[1, l, m_] + f2 * dn[2, l, m_]
                rw[l, m_] = dn[l, 0, m_] * w0 + dn[l, 1, m_] * w1 + dn[l, 2, m_] * w2
        # m_g = R2 Nᵀ f
        n0 = nmat[0, 0] * f0 + nmat[1, 0] * f1 + nmat[2, 0] * f2
        n1 = nmat[0, 1] * f0 + nmat[1, 1] * f1 + nmat[2, 1] * f2
        n2 = nmat[0, 2] * f0 + nmat[1, 2] * f1 + nmat[2, 2] * f2
        g0 = rot[ch, 0, 0] * n0 + rot[ch, 0, 1] * n1 + rot[ch, 0, 2] * n2
        g1 = rot[ch, 1, 0] * n0 + rot[ch, 1, 1] * n1 + rot[ch, 1, 2] * n2
        g2 = rot[ch, 2, 0] * n0 + rot[ch, 2, 1] * n1 + rot[ch, 2, 2] * n2
        # e_ab = m_a (anc_t[a, b] − s2_b), anc_t[i, j] = 1 for j a strict ancestor of i
        for a_ in range(na):
            ia = act[ib, a_]
            for b_ in range(na):
                jb = act[ib, b_]
                anc = ancestor[jb, ia] - (1.0 if ia == jb else 0.0)
                e[a_, b_] = mm[a_] * (anc - support[ch, jb])
        for b_ in range(na):
            jb = act[ib, b_]
            z0 = z1 = z2 = 0.0
            for a_ in range(na):
                s = e[a_, b_] * theta_dot[act[ib, a_]]
                z0 += om[0, a_] * s
                z1 += om[1, a_] * s
                z2 += om[2, a_] * s
            # ω_b × z_b, then R2ᵀ, then N
            x0 = om[1, b_] * z2 - om[2, b_] * z1
            x1 = om[2, b_] * z0 - om[0, b_] * z2
            x2 = om[0, b_] * z1 - om[1, b_] * z0
            y0 = rot[ch, 0, 0] * x0 + rot[ch, 1, 0] * x1 + rot[ch, 2, 0] * x2
            y1 = rot[ch, 0, 1] * x0 + rot[ch, 1, 1] * x1 + rot[ch, 2, 1] * x2
            y2 = rot[ch, 0, 2] * x0 + rot[ch, 1, 2] * x1 + rot[ch, 2, 2] * x2
            for l in range(3):
                dbv[l, b_] = (rw[l, 0] * bm[0, b_] + rw[l, 1] * bm[1, b_] + rw[l, 2] * bm[2, b_]
                              + nmat[l, 0] * y0 + nmat[l, 1] * y1 + nmat[l, 2] * y2)
                df[l, b_] = -k[ib, l] * bm[l, b_] - d[ib, l] * dbv[l, b_]
                qbm[l, b_] = q[l, 0] * bm[0, b_] + q[l, 1] * bm[1, b_] + q[l, 2] * bm[2, b_]
        for a_ in range(na):
            ia = act[ib, a_]
            for b_ in range(na):
                jb = act[ib, b_]
                # ω_a · (m_g × ω_b)
                mx0 = g1 * om[2, b_] - g2 * om[1, b_]
                mx1 = g2 * om[0, b_] - g0 * om[2, b_]
                mx2 = g0 * om[1, b_] - g1 * om[0, b_]
                v = (c[0, a_] * qbm[0, b_] + c[1, a_] * qbm[1, b_] + c[2, a_] * qbm[2, b_]
                     + (om[0, a_] * mx0 + om[1, a_] * mx1 + om[2, a_] * mx2) * e[a_, b_]
                     + bm[0, a_] * df[0, b_] + bm[1, a_] * df[1, b_] + bm[2, a_] * df[2, b_])
                tau_th[ia, jb] += v
                tau_thd[ia, jb] -= (bm[0, a_] * d[ib, 0] * bm[0, b_] + bm[1, a_] * d[ib, 1] * bm[1, b_]
                                    + bm[2, a_] * d[ib, 2] * bm[2, b_])


@njit(**_JIT)
def line_partials_kernel(rot, org, jw, support, ancestor, point_body, point_local, seg_from, seg_to, seg_elem,
                         tension, pts, dl, dmat, du, seg_w, fb, pb, kmat):
    """The pieces of :meth:`headneck.dynamics.partials.LinePaths.weighted_hessian` in one pass (its numpy twin).

    Fills ``pts`` (n_points, 3) [m], ``dl`` = ∂l/∂θ (n_elements, nv) [m/rad], the segment rows
    ``dmat`` (3 n_seg, nv) = D_s [m/rad] and ``du`` (n_seg, nv) = u_sᵀ D_s [m/rad] with weights
    ``seg_w`` = T/l_s [N/m], and
    ``kmat`` (nv, nv) = K(T g), the fixed-force stiffness of the weighted point gradients (upper and
    lower triangle). ``fb`` (n_bodies, 3) and ``pb`` (n_bodies, 3, 3) are work arrays.
    The segment part is then ``dmatᵀ (w ⊗ 1₃) dmat − duᵀ w du`` (two matrix products, left to BLAS).
    """
    nv = jw.shape[1]
    nb = support.shape[0]
    body_points(rot, org, point_body, point_local, np.empty_like(pts), pts)
    for e in range(dl.shape[0]):
        for k in range(nv):
            dl[e, k] = 0.0
    for b in range(nb):
        for i in range(3):
            fb[b, i] = 0.0
            for j in range(3):
                pb[b, i, j] = 0.0
    for s in range(seg_from.shape[0]):
        a, c, e = seg_from[s], seg_to[s], seg_elem[s]
        ba, bc = point_body[a], point_body[c]
        ln, u0, u1, u2 = segment(pts, a, c)
        seg_w[s] = tension[e] / ln
        for k in range(nv):
            x0, x1, x2 = segment_column(jw, k, pts, a, c, support[ba, k], support[bc, k])
            dmat[3 * s, k] = x0
            dmat[3 * s + 1, k] = x1
            dmat[3 * s + 2, k] = x2
            g = u0 * x0 + u1 * x1 + u2 * x2
            du[s, k] = g
            dl[e, k] += g
        # weighted point gradients: +T u at the segment's end, −T u at its start, summed per body
        t = tension[e]
        add_point_gradients(fb, pb, ba, bc, pts, a, c, t, u0, u1, u2)
    _stiffness_from_body_sums(jw, support, ancestor, fb, pb, kmat)


@njit(**_JIT)
def _stiffness_from_body_sums(jw, support, ancestor, fb, pb, kmat):
    """K of forces fixed in ground from per-body sums ``F = Σ f`` (nb, 3), ``P = Σ f pᵀ`` (nb, 3, 3):
    per joint b, F̄_b and P̄_b over the bodies it moves, and for every ancestor-or-self a of b
    ``K_ab = ω_a · (v0_b × F̄_b + P̄_bᵀ ω_b) − tr P̄_b (ω_a · ω_b)`` (symmetric)."""
    nv = jw.shape[1]
    nb = support.shape[0]
    for jb in range(nv):
        f0 = f1 = f2 = 0.0
        p00 = p01 = p02 = p10 = p11 = p12 = p20 = p21 = p22 = 0.0
        for b in range(nb):
            if support[b, jb] != 0.0:
                f0 += fb[b, 0]
                f1 += fb[b, 1]
                f2 += fb[b, 2]
                p00 += pb[b, 0, 0]
                p01 += pb[b, 0, 1]
                p02 += pb[b, 0, 2]
                p10 += pb[b, 1, 0]
                p11 += pb[b, 1, 1]
                p12 += pb[b, 1, 2]
                p20 += pb[b, 2, 0]
                p21 += pb[b, 2, 1]
                p22 += pb[b, 2, 2]
        v0, v1, v2 = jw[0, jb], jw[1, jb], jw[2, jb]
        w0, w1, w2 = jw[3, jb], jw[4, jb], jw[5, jb]
        h0 = v1 * f2 - v2 * f1 + p00 * w0 + p10 * w1 + p20 * w2
        h1 = v2 * f0 - v0 * f2 + p01 * w0 + p11 * w1 + p21 * w2
        h2 = v0 * f1 - v1 * f0 + p02 * w0 + p12 * w1 + p22 * w2
        tr = p00 + p11 + p22
        for ia in range(jb + 1):
            if ancestor[ia, jb] != 0.0:
                a0, a1, a2 = jw[3, ia], jw[4, ia], jw[5, ia]
                v = a0 * h0 + a1 * h1 + a2 * h2 - tr * (a0 * w0 + a1 * w1 + a2 * w2)
            else:
                v = 0.0
            kmat[ia, jb] = v
            kmat[jb, ia] = v


@njit(**_JIT)
def point_stiffness_kernel(jw, support, ancestor, bodies, points, forces, fb, pb, kmat):
    """:func:`headneck.dynamics.partials.fixed_force_stiffness` (its numpy twin) into ``kmat`` [N m/rad]."""
    for b in range(fb.shape[0]):
        for i in range(3):
            fb[b, i] = 0.0
            for j in range(3):
                pb[b, i, j] = 0.0
    for k in range(bodies.shape[0]):
        b = bodies[k]
        for i in range(3):
            fb[b, i] += forces[k, i]
            for j in range(3):
                pb[b, i, j] += forces[k, i] * points[k, j]
    _stiffness_from_body_sums(jw, support, ancestor, fb, pb, kmat)


@njit(**_JIT)
def _block_paths(rot, org, pb, pl, sf, st, sm, pts, u, lmt):
    """One output sample's path points ``pts`` (n_points, 3) [m] (``o_b + R_b x_p``, as
    :func:`headneck.dynamics._compiled_paths.body_points` without the offsets, which no output needs), segment
    directions ``u`` and MTU lengths ``lmt`` [m]. A body's rotation and origin are read once for each run of
    its points (the muscles' tables sort the points by body: one run per body)."""
    npts, p = pb.shape[0], 0
    while p < npts:
        b = pb[p]
        r00, r01, r02, o0 = rot[b, 0, 0], rot[b, 0, 1], rot[b, 0, 2], org[b, 0]
        r10, r11, r12, o1 = rot[b, 1, 0], rot[b, 1, 1], rot[b, 1, 2], org[b, 1]
        r20, r21, r22, o2 = rot[b, 2, 0], rot[b, 2, 1], rot[b, 2, 2], org[b, 2]
        while p < npts and pb[p] == b:
            x0, x1, x2 = pl[p, 0], pl[p, 1], pl[p, 2]
            pts[p, 0] = (r00 * x0 + r01 * x1 + r02 * x2) + o0
            pts[p, 1] = (r10 * x0 + r11 * x1 + r12 * x2) + o1
            pts[p, 2] = (r20 * x0 + r21 * x1 + r22 * x2) + o2
            p += 1
    for m in range(lmt.shape[0]):
        lmt[m] = 0.0
    for s in range(sf.shape[0]):  # :func:`headneck.dynamics._compiled_paths.segment`, one division
        a, b = sf[s], st[s]
        d0, d1, d2 = pts[b, 0] - pts[a, 0], pts[b, 1] - pts[a, 1], pts[b, 2] - pts[a, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        inv = 1.0 / length
        u[s, 0], u[s, 1], u[s, 2] = d0 * inv, d1 * inv, d2 * inv
        lmt[sm[s]] += length


@njit(**_JIT)
def _block_wrenches(ft, pts, u, pb, sf, st, sm, body_w):
    """One output sample's tendon forces ``ft`` [N] as body wrenches ``body_w`` (n_bodies, 6) [N; N m]
    (ground frame, about the ground origin)."""
    for b in range(body_w.shape[0]):
        for k in range(6):
            body_w[b, k] = 0.0
    for s in range(sf.shape[0]):
        bf, bt = pb[sf[s]], pb[st[s]]
        if bf == bt:  # both ends on one body: the pair cancels on it (16 of HYOID's 114 segments)
            continue
        f = ft[sm[s]]
        f0, f1, f2 = f * u[s, 0], f * u[s, 1], f * u[s, 2]
        i0 = sf[s]
        p0, p1, p2 = pts[i0, 0], pts[i0, 1], pts[i0, 2]
        # +F u at the from-point, −F u at the to-point; both moments about the ground origin are
        # p_from × F u (the pair shares its line of action)
        m0, m1, m2 = p1 * f2 - p2 * f1, p2 * f0 - p0 * f2, p0 * f1 - p1 * f0
        body_w[bf, 0] += f0
        body_w[bf, 1] += f1
        body_w[bf, 2] += f2
        body_w[bf, 3] += m0
        body_w[bf, 4] += m1
        body_w[bf, 5] += m2
        body_w[bt, 0] -= f0
        body_w[bt, 1] -= f1
        body_w[bt, 2] -= f2
        body_w[bt, 3] -= m0
        body_w[bt, 4] -= m1
        body_w[bt, 5] -= m2


@njit(**_JIT)
def _block_strain(lmt, slack, strain):
    """One output sample's MTU strains ``strain`` = (l_MT − l_s) / l_s [-] from its MTU lengths ``lmt`` [m] and the
    slack lengths ``slack`` [m] (the paper's Eq. (8), the operations of :func:`headneck.metrics.strain.mtu_strain`:
    the same bits)."""
    for m in range(lmt.shape[0]):
        strain[m] = (lmt[m] - slack[m]) / slack[m]


@njit(**_JIT)
def muscle_block_compliant(rot, org, pb, pl, sf, st, sm, lm_state, coef, breaks, ends, index, P, slack, lmt, ft,
                           lm, body_w, strain):
    """:func:`muscle_block_kernel` with compliant tendons: the tendon force and fiber length are functions
    of the states alone (:func:`headneck.dynamics._compiled_tendon.block_tendon_lanes`, the muscles as SIMD
    lanes, bit for bit :func:`headneck.dynamics._compiled_tendon.block_tendon_forces`: no fiber-velocity
    root, no MTU speed needed)."""
    npts, nseg, n = pb.shape[0], sf.shape[0], lmt.shape[1]
    pts, u = np.empty((npts, 3)), np.empty((nseg, 3))
    ws = tendon_lanes_workspace(P, ends, breaks, index, n)
    for c in range(rot.shape[0]):
        _block_paths(rot[c], org[c], pb, pl, sf, st, sm, pts, u, lmt[c])
        _block_strain(lmt[c], slack, strain[c])
        block_tendon_lanes(lmt[c], lm_state[c], coef, breaks, ends, index, ft[c], lm[c], ws)
        _block_wrenches(ft[c], pts, u, pb, sf, st, sm, body_w[c])


@njit(**_JIT)
def muscle_block_rigid(rot, org, twist, pb, pl, sf, st, sm, act, any_undamped, coef, breaks, ends, index, P,
                       i_ft, i_lm, slack, lmt, vmt, ft, lm, body_w, strain):
    """:func:`muscle_block_kernel` with rigid tendons: the set's evaluation
    (:func:`headneck.muscles._numba.evaluate_millard`) at the MTU speeds ``vmt`` from the points'
    velocities."""
    npts, nseg, n = pb.shape[0], sf.shape[0], lmt.shape[1]
    pts, vel, u = np.empty((npts, 3)), np.empty((npts, 3)), np.empty((nseg, 3))
    for c in range(rot.shape[0]):
        _block_paths(rot[c], org[c], pb, pl, sf, st, sm, pts, u, lmt[c])
        _block_strain(lmt[c], slack, strain[c])
        for p in range(npts):
            b = pb[p]
            vel[p, 0], vel[p, 1], vel[p, 2] = point_motion(twist[c, b, 0], twist[c, b, 1], twist[c, b, 2],
                                                           twist[c, b, 3], twist[c, b, 4], twist[c, b, 5],
                                                           pts[p, 0], pts[p, 1], pts[p, 2])
        for m in range(n):
            vmt[c, m] = 0.0
        for s in range(nseg):
            i0, i1 = sf[s], st[s]
            vmt[c, sm[s]] += (u[s, 0] * (vel[i1, 0] - vel[i0, 0]) + u[s, 1] * (vel[i1, 1] - vel[i0, 1])
                              + u[s, 2] * (vel[i1, 2] - vel[i0, 2]))
        out, _ = evaluate_millard(lmt[c], vmt[c], act[c], lmt[c], False, any_undamped, False,
                                  coef, breaks, ends, index, P)
        for m in range(n):
            ft[c, m] = out[i_ft, m]
            lm[c, m] = out[i_lm, m]
        _block_wrenches(ft[c], pts, u, pb, sf, st, sm, body_w[c])


def muscle_block_kernel(rot, org, twist, pb, pl, sf, st, sm, act, lm_state, compliant, any_undamped,
                        coef, breaks, ends, index, P, i_ft, i_lm, slack, lmt, vmt, ft, lm, body_w, strain):
    """Compiled twin of :meth:`headneck.forces.muscles.Muscles.block_numpy`: per sample, path points, MTU
    lengths and strains (:func:`_block_strain`, slack lengths ``slack`` [m]), the Millard2012 set's tendon forces
    and fiber lengths and the tendon forces' body wrenches
    (:func:`muscle_block_compliant`, :func:`muscle_block_rigid`: two kernels, so that a compliant set's
    run loads no fiber-velocity solve from numba's cache; ``vmt`` is left as it is with compliant
    tendons)."""
    if compliant:
        muscle_block_compliant(rot, org, pb, pl, sf, st, sm, lm_state, coef, breaks, ends, index, P, slack, lmt, ft,
                               lm, body_w, strain)
    else:
        muscle_block_rigid(rot, org, twist, pb, pl, sf, st, sm, act, any_undamped, coef, breaks, ends, index, P,
                           i_ft, i_lm, slack, lmt, vmt, ft, lm, body_w, strain)


@njit(**_JIT)
def forces_kernel(rot, org, jac, theta_dot, x, m_row, a0, point_body, point_local, seg_from, seg_to, seg_muscle,
                  u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a, tau_d, amin, length, dl, speed,
                  xdot_m, b_row, b1, b2, k, d, cos_b, rows, tau):
    """The compiled contributors' generalized forces and their sum in one call (numpy twin: each
    contributor's own ``__call__``, summed as :meth:`headneck.dynamics.HeadNeckSystem.generalized_forces`
    does).

    Row ``m_row`` of ``rows`` (n_contributors, nv) [N m] gets the muscles' ``−(∂l/∂θ)ᵀ F_T``
    (:func:`muscle_kernel`, activations and fiber lengths read from ``x`` at ``a0``) with their
    ``xdot_m``; row ``b_row`` (if >= 0) the bushings' torques (:func:`bushing_kernel`, ``cos_b``);
    the other rows hold the other contributors' forces already. ``tau`` = the rows summed in order
    (the same additions as the generic sum, so the same numbers to the bit). Returns the muscles'
    evaluation block and clamped flags.
    """
    n = u.shape[0]
    a = x[a0:a0 + n]
    lm = x[a0 + n:a0 + 2 * n] if compliant else a
    out, clamped = muscle_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                                 a, lm, u, compliant, any_undamped, coef, breaks, ends, index, P, tau_a, tau_d,
                                 amin, length, dl, speed, rows[m_row], xdot_m)
    if b_row >= 0:
        bushing_kernel(rot, jac, b1, b2, k, d, theta_dot, rows[b_row], cos_b)
    bushings_and_sum(rot, jac, theta_dot, -1, b1, b2, np.empty((0, 0), np.int64), np.empty(0, np.int64), k, d,
                     cos_b, rows, tau)
    return out, clamped


@njit(**_JIT)
def bushings_and_sum(rot, jac, theta_dot, b_row, b1, b2, act, n_act, k, d, cos_b, rows, tau):
    """The end of :func:`forces_kernel`: the bushings' torques into row ``b_row`` of ``rows`` (if >= 0;
    :func:`bushing_kernel_on` over their joints ``act``, ``n_act``; ``cos_b``), then ``tau`` [N m] = the rows summed
    in order."""
    if b_row >= 0:
        bushing_kernel_on(rot, jac, b1, b2, act, n_act, k, d, theta_dot, rows[b_row], cos_b)
    nv = tau.shape[0]
    for j in range(nv):
        tau[j] = 0.0
    for r in range(rows.shape[0]):
        for j in range(nv):
            tau[j] += rows[r, j]
