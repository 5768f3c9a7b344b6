"""Lane forms of the one-sample passes of :mod:`headneck.simulation.tree_kernels`, for its fused
:func:`~headneck.simulation.tree_kernels.passes_kernel`: :data:`LANES` samples at once, each sample's
numbers in the last (contiguous) axis of small scratch arrays, each loop over the lanes reading few arrays (the
independent samples' operations overlap; LLVM vectorizes some of the loops). Each lane does exactly the
floating-point operations of the one-sample helper it mirrors, in the same order (no fastmath: no reassociation,
no contraction), so the results are bit for bit those of the one-sample helpers: :func:`_kinematics_lanes`
(``_kinematics_one``), :func:`_inertias_lanes` (``_inertias_one``), :func:`_inertia_times_lanes` (``_inertia_times``),
:func:`_reduced_mass_lanes` (``_reduced_mass_one``), :func:`_rnea_lanes` (``_rnea_one``). Compiled with the
kernel (:func:`headneck.compiled.lazy_kernel`; plain Python without numba, never called then).
Conventions (spatial vectors in the ground frame about the ground origin, linear part first; Featherstone
2008, *Rigid Body Dynamics Algorithms*, Springer, §2.13 and chapters 5-6): the module docstring of
:mod:`headneck.simulation.tree_dynamics`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LANES", "HELPERS", "SCALAR_HELPERS"]

#: samples processed together (the lanes' axis, a compile-time constant; 8, 16 and 64 were slower in the derived
#: outputs' phase split of the example case, CPU time)
LANES = 32


def _kinematics_lanes(parent, rot0, pos0, plain, axis, iq, iv, th, c0, rot, org, jw, r, cq, sq):
    """``_kinematics_one`` on the lanes: the joint rotations ``rot`` (n_joints, 3, 3, L), origins ``org``
    (n_joints, 3, L) [m] and WORLD Jacobian ``jw`` (6, n_v, L) at the joint angles ``th[c0 + l]`` [rad] of
    the lanes ``l`` (the block's last sample past its end; ``r`` (3, 3, L), ``cq``, ``sq`` (L) scratch; the
    cosines and sines one lane at a time)."""
    nc = th.shape[0]
    for i in range(3):
        for l in range(LANES):
            org[0, i, l] = 0.0
        for m in range(3):
            for l in range(LANES):
                rot[0, i, m, l] = 1.0 if i == m else 0.0
    for j in range(1, rot0.shape[0]):
        p = parent[j]
        pl = plain[j]
        qi = iq[j - 1]
        for l in range(LANES):
            q = th[min(c0 + l, nc - 1), qi]
            cq[l], sq[l] = math.cos(q), math.sin(q)
        for i in range(3):
            if pl >= 2:
                for l in range(LANES):
                    org[j, i, l] = org[p, i, l]
            else:
                b0, b1, b2 = pos0[j, 0], pos0[j, 1], pos0[j, 2]
                for l in range(LANES):
                    org[j, i, l] = org[p, i, l] + (rot[p, i, 0, l] * b0 + rot[p, i, 1, l] * b1 + rot[p, i, 2, l] * b2)
        if not pl & 1:
            for i in range(3):
                for m in range(3):
                    b0, b1, b2 = rot0[j, 0, m], rot0[j, 1, m], rot0[j, 2, m]
                    for l in range(LANES):
                        r[i, m, l] = rot[p, i, 0, l] * b0 + rot[p, i, 1, l] * b1 + rot[p, i, 2, l] * b2
        src = rot[p] if pl & 1 else r  # an unrotated placement: the parent's rotation itself (the same numbers)
        ax = axis[j]
        i1, i2 = (ax + 1) % 3, (ax + 2) % 3
        k = iv[j - 1]
        for i in range(3):
            for l in range(LANES):
                rot[j, i, ax, l] = src[i, ax, l]
            for l in range(LANES):
                rot[j, i, i1, l] = cq[l] * src[i, i1, l] + sq[l] * src[i, i2, l]
            for l in range(LANES):
                rot[j, i, i2, l] = cq[l] * src[i, i2, l] - sq[l] * src[i, i1, l]
            for l in range(LANES):
                jw[3 + i, k, l] = rot[j, i, ax, l]
        for l in range(LANES):
            o0, o1, o2 = org[j, 0, l], org[j, 1, l], org[j, 2, l]
            a0, a1, a2 = rot[j, 0, ax, l], rot[j, 1, ax, l], rot[j, 2, ax, l]
            jw[0, k, l] = o1 * a2 - o2 * a1
            jw[1, k, l] = o2 * a0 - o0 * a2
            jw[2, k, l] = o0 * a1 - o1 * a0


def _inertias_lanes(has_body, lever, inertia, rot, org, com, icw):
    """``_inertias_one`` on the lanes: body COMs ``com`` (n_joints, 3, L) [m] and inertias about them ``icw``
    (n_joints, 3, 3, L) [kg m²] from the rotations ``rot`` (n_joints, 3, 3, L) and origins ``org``
    (n_joints, 3, L) [m]."""
    for j in range(1, rot.shape[0]):
        if not has_body[j]:
            continue
        e0, e1, e2 = lever[j, 0], lever[j, 1], lever[j, 2]
        for l in range(LANES):  # (each loop over the lanes reads few arrays: LLVM's alias checks stay few)
            for i in range(3):
                com[j, i, l] = org[j, i, l] + rot[j, i, 0, l] * e0 + rot[j, i, 1, l] * e1 + rot[j, i, 2, l] * e2
        n00, n01, n02 = inertia[j, 0, 0], inertia[j, 0, 1], inertia[j, 0, 2]
        n10, n11, n12 = inertia[j, 1, 0], inertia[j, 1, 1], inertia[j, 1, 2]
        n20, n21, n22 = inertia[j, 2, 0], inertia[j, 2, 1], inertia[j, 2, 2]
        for l in range(LANES):
            for i in range(3):
                t0 = rot[j, i, 0, l] * n00 + rot[j, i, 1, l] * n10 + rot[j, i, 2, l] * n20
                t1 = rot[j, i, 0, l] * n01 + rot[j, i, 1, l] * n11 + rot[j, i, 2, l] * n21
                t2 = rot[j, i, 0, l] * n02 + rot[j, i, 1, l] * n12 + rot[j, i, 2, l] * n22
                for k in range(3):
                    icw[j, i, k, l] = t0 * rot[j, k, 0, l] + t1 * rot[j, k, 1, l] + t2 * rot[j, k, 2, l]


def _inertia_times_lanes(m, com, icw, src, dst):
    """``_inertia_times`` on the lanes: ``dst`` (6, L) = the spatial inertia of mass ``m`` [kg] at ``com``
    (3, L) [m] with ``icw`` (3, 3, L) [kg m²] times the motion vectors ``src`` (6, L) (an acceleration
    [m/s², rad/s²] gives a force [N, N m], a twist [m/s, rad/s] a momentum [kg m/s, kg m²/s])."""
    for l in range(LANES):
        c0, c1, c2 = com[0, l], com[1, l], com[2, l]
        s0, s1, s2, s3, s4, s5 = src[0, l], src[1, l], src[2, l], src[3, l], src[4, l], src[5, l]
        l0 = m * (s0 - (c1 * s5 - c2 * s4))
        l1 = m * (s1 - (c2 * s3 - c0 * s5))
        l2 = m * (s2 - (c0 * s4 - c1 * s3))
        d3 = icw[0, 0, l] * s3 + icw[0, 1, l] * s4 + icw[0, 2, l] * s5
        d4 = icw[1, 0, l] * s3 + icw[1, 1, l] * s4 + icw[1, 2, l] * s5
        d5 = icw[2, 0, l] * s3 + icw[2, 1, l] * s4 + icw[2, 2, l] * s5
        dst[0, l], dst[1, l], dst[2, l] = l0, l1, l2
        dst[3, l] = d3 + (c1 * l2 - c2 * l1)
        dst[4, l] = d4 + (c2 * l0 - c0 * l2)
        dst[5, l] = d5 + (c0 * l1 - c1 * l0)


def _reduced_mass_lanes(parent, iv, mass, has_body, com, icw, jw, g, cols, ncol, jr, x, out, sub, resp):
    """``_reduced_mass_one`` on the lanes (its arguments and units, each sample's axis last): ``Gᵀ M G``
    [kg m²] into ``out`` (n, n, L), the bodies' Jacobians in the coordinates in ``jr`` (n_joints, n, 6, L; zero
    before a block's first lanes: a column no joint on the support moves stays zero), ``I_b J_b`` in ``x``
    (n, 6, L) and ``resp[1 + r]`` (n, 6, L) the sums of ``I_b J_b`` over the bodies with ``sub[b, r]``
    [kg m, kg m²]."""
    nj, n = com.shape[0], g.shape[1]
    flat = out.reshape(-1)
    for e in range(flat.shape[0]):
        flat[e] = 0.0
    for r in range(sub.shape[1]):
        flat = resp[1 + r].reshape(-1)
        for e in range(flat.shape[0]):
            flat[e] = 0.0
    for j in range(1, nj):
        p, k = parent[j], iv[j - 1]
        na = ncol[j]
        for ia in range(na):
            m = cols[j, ia]
            gkm = g[k, m]
            dj, sp = jr[j, m], jr[p, m]
            if gkm != 0.0:
                for l in range(LANES):
                    for i in range(6):
                        dj[i, l] = sp[i, l] + jw[i, k, l] * gkm
            else:
                for l in range(LANES):
                    for i in range(6):
                        dj[i, l] = sp[i, l]
        if not has_body[j]:
            continue
        for ia in range(na):
            m = cols[j, ia]
            _inertia_times_lanes(mass[j], com[j], icw[j], jr[j, m], x[m])
            for r in range(sub.shape[1]):
                if sub[j, r]:
                    rm, xm = resp[1 + r, m], x[m]
                    for l in range(LANES):
                        for i in range(6):
                            rm[i, l] += xm[i, l]
        for ia in range(na):
            a = cols[j, ia]
            ja = jr[j, a]
            for ib in range(ia, na):
                b = cols[j, ib]
                xb = x[b]
                for l in range(LANES):
                    acc = 0.0
                    for i in range(6):
                        acc += ja[i, l] * xb[i, l]
                    out[a, b, l] += acc
    for a in range(n):
        for b in range(a + 1, n):
            for l in range(LANES):
                out[b, a, l] = out[a, b, l]


def _rnea_lanes(parent, iv, mass, has_body, com, icw, jw, thd, thdd, field, tau, wrench, acc, vel, h, g):
    """``_rnea_one`` on the lanes (its arguments and units, each sample's axis last): rates ``thd`` (n_v, L)
    [rad/s], accelerations ``thdd`` (n_v) [rad/s²] the same in every lane, field ``field`` (3, L) [m/s²]; into
    ``tau`` (n_v, L) [N m], ``wrench`` [N, N m], ``acc`` [m/s², rad/s²] and ``vel`` [m/s, rad/s]
    (n_joints, 6, L) (scratch ``h``, ``g`` (6, L))."""
    for l in range(LANES):
        for i in range(6):
            vel[0, i, l] = 0.0
            acc[0, i, l] = -field[i, l] if i < 3 else 0.0
    nj = com.shape[0]
    for j in range(1, nj):
        p = parent[j]
        k = iv[j - 1]
        qdd = thdd[k]
        for l in range(LANES):  # (split from the accelerations' loop: fewer arrays, fewer alias checks)
            qd = thd[k, l]
            for i in range(6):
                vel[j, i, l] = vel[p, i, l] + jw[i, k, l] * qd
        for l in range(LANES):
            qd = thd[k, l]
            v0, v1, v2, w0, w1, w2 = vel[j, 0, l], vel[j, 1, l], vel[j, 2, l], vel[j, 3, l], vel[j, 4, l], vel[j, 5, l]
            s0, s1, s2, s3, s4, s5 = jw[0, k, l], jw[1, k, l], jw[2, k, l], jw[3, k, l], jw[4, k, l], jw[5, k, l]
            acc[j, 0, l] = acc[p, 0, l] + s0 * qdd + (w1 * s2 - w2 * s1 + v1 * s5 - v2 * s4) * qd
            acc[j, 1, l] = acc[p, 1, l] + s1 * qdd + (w2 * s0 - w0 * s2 + v2 * s3 - v0 * s5) * qd
            acc[j, 2, l] = acc[p, 2, l] + s2 * qdd + (w0 * s1 - w1 * s0 + v0 * s4 - v1 * s3) * qd
            acc[j, 3, l] = acc[p, 3, l] + s3 * qdd + (w1 * s5 - w2 * s4) * qd
            acc[j, 4, l] = acc[p, 4, l] + s4 * qdd + (w2 * s3 - w0 * s5) * qd
            acc[j, 5, l] = acc[p, 5, l] + s5 * qdd + (w0 * s4 - w1 * s3) * qd
        if not has_body[j]:
            for l in range(LANES):
                for i in range(6):
                    wrench[j, i, l] = 0.0
            continue
        _inertia_times_lanes(mass[j], com[j], icw[j], vel[j], h)
        _inertia_times_lanes(mass[j], com[j], icw[j], acc[j], g)
        for l in range(LANES):
            v0, v1, v2, w0, w1, w2 = vel[j, 0, l], vel[j, 1, l], vel[j, 2, l], vel[j, 3, l], vel[j, 4, l], vel[j, 5, l]
            wrench[j, 0, l] = g[0, l] + w1 * h[2, l] - w2 * h[1, l]
            wrench[j, 1, l] = g[1, l] + w2 * h[0, l] - w0 * h[2, l]
            wrench[j, 2, l] = g[2, l] + w0 * h[1, l] - w1 * h[0, l]
            wrench[j, 3, l] = g[3, l] + w1 * h[5, l] - w2 * h[4, l] + v1 * h[2, l] - v2 * h[1, l]
            wrench[j, 4, l] = g[4, l] + w2 * h[3, l] - w0 * h[5, l] + v2 * h[0, l] - v0 * h[2, l]
            wrench[j, 5, l] = g[5, l] + w0 * h[4, l] - w1 * h[3, l] + v0 * h[1, l] - v1 * h[0, l]
    for l in range(LANES):
        for i in range(6):
            wrench[0, i, l] = 0.0
    for j in range(nj - 1, 0, -1):  # _add_up: the transmitted wrenches
        p = parent[j]
        if p > 0:
            for l in range(LANES):
                for i in range(6):
                    wrench[p, i, l] += wrench[j, i, l]
    for j in range(1, nj):
        k = iv[j - 1]
        for l in range(LANES):
            s = 0.0
            for i in range(6):
                s += jw[i, k, l] * wrench[j, i, l]
            tau[k, l] = s


def _passes_lanes(parent, rot0, pos0, plain, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, cols,
                  ncol, sub, joint, r_local, p_local, plain_f, keep, jw, resp, ic_r, mr, tau, twist, rot_k, org_k,
                  wrench_k, acc_k, vel_k, rot_f, org_f):
    """:func:`~headneck.simulation.tree_kernels._passes_source` in the coordinates (``Gᵀ M G`` [kg m²]; its arguments, units and outputs), the samples
    :data:`LANES` at a time: the kinematics on the lanes (:func:`_kinematics_lanes`), each sample's frames and
    kept rows from its lane (``_frames_one``, ``_take_rows``), its rates and field copied into the lanes, then the
    bodies' inertias, ``Gᵀ M G`` with the maps and the pass at zero accelerations on the lanes (this module's
    helpers: the same operations in the same order per sample, bit for bit), and their outputs copied back per
    sample. The last lanes past the block's end repeat its last sample (the same numbers written twice)."""
    nj, nv, n, nc, L = rot0.shape[0], jw.shape[2], g.shape[1], th.shape[0], LANES
    r, cq, sq = np.empty((3, 3, L)), np.empty(L), np.empty(L)
    rot_l, org_l, jw_l = np.empty((nj, 3, 3, L)), np.empty((nj, 3, L)), np.empty((6, nv, L))
    thd_l, field_l, zero = np.empty((nv, L)), np.empty((3, L)), np.zeros(nv)
    com, icw = np.zeros((nj, 3, L)), np.zeros((nj, 3, 3, L))
    jr, x = np.zeros((nj, n, 6, L)), np.empty((n, 6, L))
    mr_l, resp_l, tau_l = np.empty((n, n, L)), np.empty((3, n, 6, L)), np.empty((nv, L))
    wrench, acc, vel, h, gv = (np.empty((nj, 6, L)), np.empty((nj, 6, L)), np.empty((nj, 6, L)), np.empty((6, L)),
                               np.empty((6, L)))
    skj = keep[0]
    for c0 in range(0, nc, L):
        _kinematics_lanes(parent, rot0, pos0, plain, axis, iq, iv, th, c0, rot_l, org_l, jw_l, r, cq, sq)
        for l in range(L):  # (the lanes past the end take the last sample's rates and field; its frames once)
            c = min(c0 + l, nc - 1)
            if c == c0 + l:
                rot, org = rot_l[:, :, :, l], org_l[:, :, l]
                _frames_one(rot, org, joint, r_local, p_local, plain_f, rot_f[c], org_f[c])
                _take_rows(keep, org, rot, org_k[c], rot_k[c])
            for k in range(nv):
                thd_l[k, l] = thd[c, k]
            for i in range(3):
                field_l[i, l] = field[c, i]
        _inertias_lanes(has_body, lever, inertia, rot_l, org_l, com, icw)
        _reduced_mass_lanes(parent, iv, mass, has_body, com, icw, jw_l, g, cols, ncol, jr, x, mr_l, sub, resp_l)
        _rnea_lanes(parent, iv, mass, has_body, com, icw, jw_l, thd_l, zero, field_l, tau_l, wrench, acc, vel, h, gv)
        nl = min(L, nc - c0)  # the lanes to copy back (the element outer, the lanes inner: contiguous reads)
        for i in range(6):
            for k in range(nv):
                for l in range(nl):
                    jw[c0 + l, i, k] = jw_l[i, k, l]
        for a in range(n):
            for b in range(n):
                for l in range(nl):
                    mr[c0 + l, a, b] = mr_l[a, b, l]
        for m in range(n):
            for i in range(6):  # the skull joint's Jacobian in the coordinates (zero where nothing moves it)
                for l in range(nl):
                    resp[c0 + l, 0, i, m] = jr[skj, m, i, l]
                for l in range(nl):
                    resp[c0 + l, 1, i, m] = resp_l[1, m, i, l]
                for l in range(nl):
                    resp[c0 + l, 2, i, m] = resp_l[2, m, i, l]
        for k in range(nv):
            for l in range(nl):
                tau[c0 + l, k] = tau_l[k, l]
        for fr in range(joint.shape[0]):
            j = joint[fr]
            for i in range(6):
                for l in range(nl):
                    twist[c0 + l, fr, i] = vel[j, i, l]
        for a in range(keep.shape[0]):
            j = keep[a]
            for i in range(6):
                for l in range(nl):
                    wrench_k[c0 + l, a, i] = wrench[j, i, l]
                for l in range(nl):
                    acc_k[c0 + l, a, i] = acc[j, i, l]
                for l in range(nl):
                    vel_k[c0 + l, a, i] = vel[j, i, l]


#: the module-level functions the lanes call (compiled with the kernel, inlined)
HELPERS = ("_kinematics_lanes", "_inertias_lanes", "_inertia_times_lanes", "_reduced_mass_lanes", "_rnea_lanes")
#: the one-sample helpers of :mod:`headneck.simulation.tree_kernels` :func:`_passes_lanes` calls, set here (its
#: compiled ones) by ``tree_kernels._bind_lanes`` before the kernel compiles (this module does not import it)
SCALAR_HELPERS = ("_frames_one", "_take_rows")
_frames_one = _take_rows = None
