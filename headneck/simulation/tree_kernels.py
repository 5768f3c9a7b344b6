"""The compiled kernels of :mod:`headneck.simulation.tree_dynamics` (numba, compiled on first use by
:func:`headneck.compiled.lazy_kernel`; without numba these stay plain Python and the numpy twins of
:class:`~headneck.simulation.tree_dynamics.RevoluteTree` run instead).

Each pass is written once for one sample (``*_one``: the joint placements and WORLD Jacobian, the bodies'
world inertias, the reduced or full mass matrix, the Newton-Euler pass, the part of it linear in the
accelerations, frame placements); the kernels loop over a block's samples calling them: one kernel per
pass (:func:`kinematics_kernel` ... :func:`accelerated_kernel`), and the fused one the derived outputs
use (:func:`passes_kernel`: kinematics, inertias, mass matrix, the pass at zero accelerations and the body
frames of a sample together, keeping only what the outputs read), which computes each body's world inertia
once per sample instead of once per pass; in the coordinates it runs the bodies' passes on 32 samples at once
(:mod:`headneck.simulation.tree_lanes`, the same operations per sample: the same bits). The outputs' kernel after the loads (the response and the head and
neck signals) is in :mod:`headneck.simulation.tree_response_kernels`.
Conventions (spatial vectors in the ground frame about the ground origin, linear part first; Featherstone
2008, *Rigid Body Dynamics Algorithms*, Springer, §2.13 and chapters 5-6): the module docstring of
:mod:`headneck.simulation.tree_dynamics`.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import bind_helpers, lazy_kernel

__all__ = ["kinematics_kernel", "frames_kernel", "mass_matrix_kernel", "rnea_kernel", "accelerated_kernel",
           "reduced_mass_matrix_kernel", "passes_kernel", "passes_samples_kernel"]


# ------------------------------------------------------------------ one sample
def _plain_placements(rot, pos, plain):
    """``plain[j]`` = 1 where the placement ``rot[j]`` (3, 3) is the identity, + 2 where ``pos[j]`` (3) is
    zero (exactly: most of a HYOID model's joints sit unrotated on their parent's frame, 24 of 25 joint
    placements), so that :func:`_kinematics_one` and :func:`_frames_one` copy instead of multiplying by
    ones and zeros (the same numbers: ``x·1 + y·0 + z·0 = x`` for finite x, y, z)."""
    for j in range(rot.shape[0]):
        f = 1
        for i in range(3):
            for m in range(3):
                if rot[j, i, m] != (1.0 if i == m else 0.0):
                    f = 0
        if pos[j, 0] == 0.0 and pos[j, 1] == 0.0 and pos[j, 2] == 0.0:
            f += 2
        plain[j] = f


def _kinematics_one(parent, rot0, pos0, plain, axis, iq, iv, th, rot, org, jw, r):
    """One sample's joint rotations ``rot`` (n_joints, 3, 3), origins ``org`` (n_joints, 3) [m] and WORLD
    Jacobian ``jw`` (6, n_v) at the joint angles ``th`` [rad] (``r``: 3 × 3 scratch; ``plain`` of
    :func:`_plain_placements` for ``rot0``, ``pos0``)."""
    for i in range(3):
        org[0, i] = 0.0
        for m in range(3):
            rot[0, i, m] = 1.0 if i == m else 0.0
    for j in range(1, rot0.shape[0]):
        p = parent[j]
        pl = plain[j]
        for i in range(3):
            if pl >= 2:
                org[j, i] = org[p, i]
            else:
                org[j, i] = org[p, i] + (rot[p, i, 0] * pos0[j, 0] + rot[p, i, 1] * pos0[j, 1]
                                         + rot[p, i, 2] * pos0[j, 2])
            for m in range(3):
                if pl & 1:
                    r[i, m] = rot[p, i, m]
                else:
                    r[i, m] = rot[p, i, 0] * rot0[j, 0, m] + rot[p, i, 1] * rot0[j, 1, m] + rot[p, i, 2] * rot0[j, 2, m]
        ax = axis[j]
        i1, i2 = (ax + 1) % 3, (ax + 2) % 3
        q = th[iq[j - 1]]
        cq, sq = math.cos(q), math.sin(q)
        k = iv[j - 1]
        for i in range(3):
            rot[j, i, ax] = r[i, ax]
            rot[j, i, i1] = cq * r[i, i1] + sq * r[i, i2]
            rot[j, i, i2] = cq * r[i, i2] - sq * r[i, i1]
            jw[3 + i, k] = rot[j, i, ax]
        o0, o1, o2 = org[j, 0], org[j, 1], org[j, 2]
        a0, a1, a2 = rot[j, 0, ax], rot[j, 1, ax], rot[j, 2, ax]
        jw[0, k] = o1 * a2 - o2 * a1
        jw[1, k] = o2 * a0 - o0 * a2
        jw[2, k] = o0 * a1 - o1 * a0


def _inertias_one(has_body, lever, inertia, rot, org, com, icw, t):
    """One sample's body COMs ``com`` (n_joints, 3) [m] and inertias about them ``icw`` (n_joints, 3, 3)
    [kg m²], ground frame: ``R lever + o`` and ``R I Rᵀ`` for each joint with a body (``t``: 3 × 3 scratch)."""
    for j in range(1, rot.shape[0]):
        if not has_body[j]:
            continue
        for i in range(3):
            com[j, i] = org[j, i] + rot[j, i, 0] * lever[j, 0] + rot[j, i, 1] * lever[j, 1] + rot[j, i, 2] * lever[j, 2]
        for i in range(3):
            for b in range(3):
                t[i, b] = rot[j, i, 0] * inertia[j, 0, b] + rot[j, i, 1] * inertia[j, 1, b] \
                    + rot[j, i, 2] * inertia[j, 2, b]
        for i in range(3):
            for k in range(3):
                icw[j, i, k] = t[i, 0] * rot[j, k, 0] + t[i, 1] * rot[j, k, 1] + t[i, 2] * rot[j, k, 2]


def _spatial_inertia(m, com, icw, out):
    """``out`` (6, 6) = the spatial inertia about the ground origin of mass ``m`` [kg] at ``com`` (3)
    [m] with inertia ``icw`` (3, 3) [kg m²] about the COM, ground frame."""
    c0, c1, c2 = com[0], com[1], com[2]
    cc = c0 * c0 + c1 * c1 + c2 * c2
    for i in range(3):
        for k in range(3):
            out[i, k] = m if i == k else 0.0
            out[3 + i, 3 + k] = icw[i, k] + m * ((cc if i == k else 0.0) - com[i] * com[k])
    # upper right −m ĉ, lower left m ĉ (ĉ u = c × u)
    out[0, 3], out[0, 4], out[0, 5] = 0.0, m * c2, -m * c1
    out[1, 3], out[1, 4], out[1, 5] = -m * c2, 0.0, m * c0
    out[2, 3], out[2, 4], out[2, 5] = m * c1, -m * c0, 0.0
    for i in range(3):
        for k in range(3):
            out[3 + i, k] = -out[i, 3 + k]


def _add_up(parent, x):
    """``x[parent[j]] += x[j]`` from the leaves up (a child has a higher index than its parent), so each
    joint's row ends as the sum over its subtree; joint 0 (the ground) takes nothing."""
    flat = x.reshape(x.shape[0], -1)  # x is contiguous: a view
    for j in range(flat.shape[0] - 1, 0, -1):
        p = parent[j]
        if p > 0:
            for i in range(flat.shape[1]):
                flat[p, i] += flat[j, i]


def _active_columns(parent, iv, g, cols, ncol):
    """Each joint's coordinates that move it: ``cols[j, :ncol[j]]`` (ascending) the columns ``m`` with a
    non-zero ``G[k, m]`` for a joint ``k`` on ``j``'s support (the non-zero columns of its Jacobian in the
    coordinates; joint 0 none)."""
    nj, n = parent.shape[0], g.shape[1]
    ncol[0] = 0
    for j in range(1, nj):
        p, k = parent[j], iv[j - 1]
        c = 0
        for m in range(n):
            on = g[k, m] != 0.0
            if not on:
                for a in range(ncol[p]):
                    if cols[p, a] == m:
                        on = True
                        break
            if on:
                cols[j, c] = m
                c += 1
        ncol[j] = c


def _reduced_mass_one(parent, iv, mass, has_body, com, icw, jw, g, cols, ncol, jr, col, x, out, sub, resp):
    """One sample's ``Gᵀ M G`` [kg m²] into ``out`` (n, n) as ``Σ_b J_bᵀ I_b J_b`` over the bodies, ``J_b`` (6, n)
    each body's Jacobian in the coordinates (its joints' columns times their rows of ``G``, accumulated
    down the tree in ``jr``; G's zeros skipped), ``I_b J_b`` column by column (:func:`_inertia_times`) on
    the body's non-zero columns only (``cols``, ``ncol`` of :func:`_active_columns`: in the coupled model a
    vertebra moves with half the coordinates, and the skipped products are exact zeros).
    Scratch: ``jr`` (n_joints, 6, n) zero-filled before a block's first sample (only the active columns are
    written), ``col`` (2, 6), ``x`` (6, n). With it, the maps of the derived outputs' response
    (:func:`_passes_samples`, the per-sample reference of the lanes' :func:`_passes_source`): ``resp[1 + r]`` (6, n) = ``Σ_b I_b J_b`` over the bodies with ``sub[b, r]``
    (the subtree of a reaction joint: the transmitted wrench [N, N m] per rad/s² of q̈ at zero rates and
    field; [kg m, kg m²]), from the
    same ``I_b J_b`` columns (``resp[0]`` untouched; ``sub`` all zero: nothing summed)."""
    nj, n = com.shape[0], g.shape[1]
    for a in range(n):
        for b in range(n):
            out[a, b] = 0.0
    for r in range(sub.shape[1]):
        for i in range(6):
            for m in range(n):
                resp[1 + r, i, m] = 0.0
    src, dst = col[0], col[1]
    for j in range(1, nj):
        p, k = parent[j], iv[j - 1]
        na = ncol[j]
        for ia in range(na):  # a column no joint on the support moves stays zero (jr's entries never written)
            m = cols[j, ia]
            gkm = g[k, m]
            if gkm != 0.0:
                for i in range(6):
                    jr[j, i, m] = jr[p, i, m] + jw[i, k] * gkm
            else:
                for i in range(6):
                    jr[j, i, m] = jr[p, i, m]
        if not has_body[j]:
            continue
        for ia in range(na):
            m = cols[j, ia]
            for i in range(6):
                src[i] = jr[j, i, m]
            _inertia_times(mass[j], com[j], icw[j], src, dst)
            for i in range(6):
                x[i, m] = dst[i]
            for r in range(sub.shape[1]):
                if sub[j, r]:
                    for i in range(6):
                        resp[1 + r, i, m] += dst[i]
        for ia in range(na):
            a = cols[j, ia]
            for ib in range(ia, na):
                b = cols[j, ib]
                acc = 0.0
                for i in range(6):
                    acc += jr[j, i, a] * x[i, b]
                out[a, b] += acc
    for a in range(n):
        for b in range(a + 1, n):
            out[b, a] = out[a, b]


def _mass_one(parent, iv, mass, has_body, com, icw, jw, ic, f, out):
    """One sample's joint-space mass matrix [kg m²] into ``out`` (n_v, n_v) by composite rigid bodies (scratch,
    left holding each joint's composite inertia ``ic`` (n_joints, 6, 6) [kg, kg m; kg m, kg m²] and in ``f``
    (6, n_v) column ``k_j`` (joint ``j``'s velocity index) ``Ic_j S_j`` [kg m, kg m²])."""
    nj = com.shape[0]
    for j in range(1, nj):
        if has_body[j]:
            _spatial_inertia(mass[j], com[j], icw[j], ic[j])
        else:  # a massless joint frame (e.g. between a level's three rotations)
            for i in range(6):
                for k in range(6):
                    ic[j, i, k] = 0.0
    _add_up(parent, ic)  # composite inertias
    for i in range(out.shape[0]):
        for k in range(out.shape[1]):
            out[i, k] = 0.0
    for j in range(1, nj):
        kj = iv[j - 1]
        for i in range(6):
            s = 0.0
            for k in range(6):
                s += ic[j, i, k] * jw[k, kj]
            f[i, kj] = s
        a = j
        while a > 0:  # M[k_a, k_j] = S_aᵀ Ic_j S_j for a ancestor of j (or j itself)
            ka = iv[a - 1]
            s = 0.0
            for i in range(6):
                s += jw[i, ka] * f[i, kj]
            out[ka, kj] = s
            out[kj, ka] = s
            a = parent[a]


def _inertia_times(m, com, icw, src, dst):
    """``dst`` (6) = the spatial inertia about the origin of mass ``m`` [kg] at ``com`` [m] with ``icw`` [kg m²]
    about it times the motion vector ``src`` (6): ``[m (v − c × ω); c × (·) + I_c ω]`` (an acceleration
    [m/s², rad/s²] gives a force [N, N m], a twist [m/s, rad/s] a momentum [kg m/s, kg m²/s])."""
    c0, c1, c2 = com[0], com[1], com[2]
    l0 = m * (src[0] - (c1 * src[5] - c2 * src[4]))
    l1 = m * (src[1] - (c2 * src[3] - c0 * src[5]))
    l2 = m * (src[2] - (c0 * src[4] - c1 * src[3]))
    dst[0], dst[1], dst[2] = l0, l1, l2
    for i in range(3):
        dst[3 + i] = icw[i, 0] * src[3] + icw[i, 1] * src[4] + icw[i, 2] * src[5]
    dst[3] += c1 * l2 - c2 * l1
    dst[4] += c2 * l0 - c0 * l2
    dst[5] += c0 * l1 - c1 * l0


def _accelerated_one(parent, iv, mass, has_body, com, icw, jw, thdd, wrench, acc):
    """One sample's part of the Newton-Euler pass linear in the joint accelerations ``thdd`` [rad/s²] (zero
    rates, no field) into ``wrench`` [N, N m] and ``acc`` [m/s², rad/s²] (n_joints, 6)."""
    for i in range(6):
        acc[0, i] = 0.0
        wrench[0, i] = 0.0
    for j in range(1, com.shape[0]):
        p, k = parent[j], iv[j - 1]
        for i in range(6):
            acc[j, i] = acc[p, i] + jw[i, k] * thdd[k]
        if has_body[j]:
            _inertia_times(mass[j], com[j], icw[j], acc[j], wrench[j])
        else:
            for i in range(6):
                wrench[j, i] = 0.0
    _add_up(parent, wrench)  # transmitted wrenches


def _rnea_one(parent, iv, mass, has_body, com, icw, jw, thd, thdd, field, tau, wrench, acc, vel, h, g):
    """One sample's recursive Newton-Euler pass (rates ``thd`` [rad/s], accelerations ``thdd`` [rad/s²], field
    ``field`` [m/s²]) into ``tau`` (n_v) [N m], ``wrench`` [N, N m], ``acc`` [m/s², rad/s²] and ``vel``
    [m/s, rad/s] (n_joints, 6) (scratch ``h``, ``g`` (6))."""
    for i in range(6):
        vel[0, i] = 0.0
        acc[0, i] = -field[i] if i < 3 else 0.0
    nj = com.shape[0]
    for j in range(1, nj):
        p = parent[j]
        k = iv[j - 1]
        qd, qdd = thd[k], thdd[k]
        for i in range(6):
            vel[j, i] = vel[p, i] + jw[i, k] * qd
        v0, v1, v2, w0, w1, w2 = vel[j, 0], vel[j, 1], vel[j, 2], vel[j, 3], vel[j, 4], vel[j, 5]
        s0, s1, s2, s3, s4, s5 = jw[0, k], jw[1, k], jw[2, k], jw[3, k], jw[4, k], jw[5, k]
        # A_j = A_p + S q̈ + (V_j × S) q̇, the motion cross product [ω × s_v + v × s_ω; ω × s_ω]
        acc[j, 0] = acc[p, 0] + s0 * qdd + (w1 * s2 - w2 * s1 + v1 * s5 - v2 * s4) * qd
        acc[j, 1] = acc[p, 1] + s1 * qdd + (w2 * s0 - w0 * s2 + v2 * s3 - v0 * s5) * qd
        acc[j, 2] = acc[p, 2] + s2 * qdd + (w0 * s1 - w1 * s0 + v0 * s4 - v1 * s3) * qd
        acc[j, 3] = acc[p, 3] + s3 * qdd + (w1 * s5 - w2 * s4) * qd
        acc[j, 4] = acc[p, 4] + s4 * qdd + (w2 * s3 - w0 * s5) * qd
        acc[j, 5] = acc[p, 5] + s5 * qdd + (w0 * s4 - w1 * s3) * qd
        # the body's wrench I A + V ×* (I V), with I V = [m (v − c × ω); c × (·) + I_c ω]
        if not has_body[j]:
            for i in range(6):
                wrench[j, i] = 0.0
            continue
        _inertia_times(mass[j], com[j], icw[j], vel[j], h)
        _inertia_times(mass[j], com[j], icw[j], acc[j], g)
        wrench[j, 0] = g[0] + w1 * h[2] - w2 * h[1]
        wrench[j, 1] = g[1] + w2 * h[0] - w0 * h[2]
        wrench[j, 2] = g[2] + w0 * h[1] - w1 * h[0]
        wrench[j, 3] = g[3] + w1 * h[5] - w2 * h[4] + v1 * h[2] - v2 * h[1]
        wrench[j, 4] = g[4] + w2 * h[3] - w0 * h[5] + v2 * h[0] - v0 * h[2]
        wrench[j, 5] = g[5] + w0 * h[4] - w1 * h[3] + v0 * h[1] - v1 * h[0]
    for i in range(6):
        wrench[0, i] = 0.0
    _add_up(parent, wrench)  # transmitted wrenches
    for j in range(1, nj):
        k = iv[j - 1]
        s = 0.0
        for i in range(6):
            s += jw[i, k] * wrench[j, i]
        tau[k] = s


def _frames_one(rot, org, joint, r_local, p_local, plain, rot_f, org_f):
    """One sample's frame rotations ``R_j R_f`` and origins ``o_j + R_j p_f`` (``j`` a frame's joint; ``plain``
    of :func:`_plain_placements` for ``r_local``, ``p_local``)."""
    for f in range(joint.shape[0]):
        j = joint[f]
        pl = plain[f]
        for i in range(3):
            for k in range(3):
                if pl & 1:
                    rot_f[f, i, k] = rot[j, i, k]
                else:
                    rot_f[f, i, k] = rot[j, i, 0] * r_local[f, 0, k] + rot[j, i, 1] * r_local[f, 1, k] \
                        + rot[j, i, 2] * r_local[f, 2, k]
            if pl >= 2:
                org_f[f, i] = org[j, i]
            else:
                org_f[f, i] = org[j, i] + (rot[j, i, 0] * p_local[f, 0] + rot[j, i, 1] * p_local[f, 1]
                                           + rot[j, i, 2] * p_local[f, 2])


# ------------------------------------------------------------------ kernels over a block
def _kinematics_source(parent, rot0, pos0, axis, iq, iv, th, rot, org, jw):
    """Compiled twin of ``RevoluteTree.numpy``: :func:`_kinematics_one` per sample into ``rot``
    (C, n_joints, 3, 3), ``org`` (C, n_joints, 3) and ``jw`` (C, 6, n_v)."""
    r, plain = np.empty((3, 3)), np.empty(rot0.shape[0], np.intp)
    _plain_placements(rot0, pos0, plain)
    for c in range(th.shape[0]):
        _kinematics_one(parent, rot0, pos0, plain, axis, iq, iv, th[c], rot[c], org[c], jw[c], r)


def _reduced_mass_matrix_source(parent, iv, mass, lever, inertia, has_body, rot, org, jw, g, out):
    """Compiled twin of ``RevoluteTree.reduced_mass_matrix_numpy``: ``Gᵀ M G`` per sample into ``out``
    (C, n, n) (:func:`_reduced_mass_one`)."""
    nj, n = rot.shape[1], g.shape[1]
    jr = np.zeros((nj, 6, n))
    col, x, t = np.empty((2, 6)), np.empty((6, n)), np.empty((3, 3))
    com, icw = np.zeros((nj, 3)), np.zeros((nj, 3, 3))
    cols, ncol = np.empty((nj, n), np.intp), np.empty(nj, np.intp)
    _active_columns(parent, iv, g, cols, ncol)
    sub, resp = np.zeros((nj, 0), np.bool_), np.empty((1, 6, n))  # no response maps
    for c in range(rot.shape[0]):
        _inertias_one(has_body, lever, inertia, rot[c], org[c], com, icw, t)
        _reduced_mass_one(parent, iv, mass, has_body, com, icw, jw[c], g, cols, ncol, jr, col, x, out[c], sub, resp)


def _mass_matrix_source(parent, iv, mass, lever, inertia, has_body, rot, org, jw, out):
    """Compiled twin of ``RevoluteTree.mass_matrix_numpy``: composite rigid bodies per sample into ``out``
    (C, n_v, n_v) (:func:`_mass_one`)."""
    nj = rot.shape[1]
    ic, f, t = np.zeros((nj, 6, 6)), np.empty((6, jw.shape[2])), np.empty((3, 3))
    com, icw = np.zeros((nj, 3)), np.zeros((nj, 3, 3))
    for c in range(rot.shape[0]):
        _inertias_one(has_body, lever, inertia, rot[c], org[c], com, icw, t)
        _mass_one(parent, iv, mass, has_body, com, icw, jw[c], ic, f, out[c])


def _accelerated_source(parent, iv, mass, lever, inertia, has_body, rot, org, jw, thdd, wrench, acc):
    """Compiled twin of ``RevoluteTree.accelerated_numpy``: :func:`_accelerated_one` per sample into
    ``wrench`` [N, N m] and ``acc`` [m/s², rad/s²] (C, n_joints, 6)."""
    nj = rot.shape[1]
    t, com, icw = np.empty((3, 3)), np.zeros((nj, 3)), np.zeros((nj, 3, 3))
    for c in range(rot.shape[0]):
        _inertias_one(has_body, lever, inertia, rot[c], org[c], com, icw, t)
        _accelerated_one(parent, iv, mass, has_body, com, icw, jw[c], thdd[c], wrench[c], acc[c])


def _rnea_source(parent, iv, mass, lever, inertia, has_body, rot, org, jw, thd, thdd, field, tau, wrench, acc,
                 vel):
    """Compiled twin of ``RevoluteTree.rnea_numpy``: :func:`_rnea_one` per sample into ``tau`` (C, n_v) [N m],
    ``wrench`` [N, N m], ``acc`` [m/s², rad/s²] and ``vel`` [m/s, rad/s] (C, n_joints, 6)."""
    nj = rot.shape[1]
    t, com, icw = np.empty((3, 3)), np.zeros((nj, 3)), np.zeros((nj, 3, 3))
    h, g = np.empty(6), np.empty(6)
    for c in range(rot.shape[0]):
        _inertias_one(has_body, lever, inertia, rot[c], org[c], com, icw, t)
        _rnea_one(parent, iv, mass, has_body, com, icw, jw[c], thd[c], thdd[c], field[c], tau[c], wrench[c],
                  acc[c], vel[c], h, g)


def _frames_source(rot, org, joint, r_local, p_local, rot_f, org_f):
    """Compiled twin of ``RevoluteTree.frames_numpy``: :func:`_frames_one` per sample."""
    plain = np.empty(joint.shape[0], np.intp)
    _plain_placements(r_local, p_local, plain)
    for c in range(rot.shape[0]):
        _frames_one(rot[c], org[c], joint, r_local, p_local, plain, rot_f[c], org_f[c])


def _take_rows(rows, vec, mat, vec_out, mat_out):
    """``vec_out[a] = vec[rows[a]]`` (3) and ``mat_out[a] = mat[rows[a]]`` (3, 3) for each ``a``."""
    for a in range(rows.shape[0]):
        j = rows[a]
        for i in range(3):
            vec_out[a, i] = vec[j, i]
            for k in range(3):
                mat_out[a, i, k] = mat[j, i, k]


def _ancestry(parent, anc):
    """``anc[a, j]`` = joint ``a`` is joint ``j`` or one of its ancestors (joint 0 excluded)."""
    nj = parent.shape[0]
    for a in range(nj):
        for j in range(nj):
            anc[a, j] = False
    for j in range(1, nj):
        a = j
        while a > 0:
            anc[a, j] = True
            a = parent[a]


def _passes_source(parent, rot0, pos0, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, full,
                   joint, r_local, p_local, keep, jw, resp, ic_r, mr, tau, twist, rot_k, org_k, wrench_k, acc_k, vel_k,
                   rot_f, org_f):
    """Compiled twin of ``RevoluteTree.passes_numpy``: per sample the kinematics, the bodies' world
    inertias, the mass matrix [kg m²] (``full``: the joint space one; else ``Gᵀ M G``, ``g`` = G [1]) into
    ``mr``, the Newton-Euler
    pass at zero accelerations and the frames, each joint's placement, inertia and pass in per-sample scratch
    and kept only where the derived outputs read it: the WORLD Jacobian ``jw`` [m/rad, 1], the torques ``tau``
    [N m], the frames' twists ``twist`` [m/s, rad/s] (their joints' ``joint``), the rotations [1], origins [m],
    wrenches [N, N m], accelerations [m/s², rad/s²] and twists [m/s, rad/s] of the joints ``keep`` (the outputs'
    arrays are about a third of the whole pass'), and the maps ``resp`` (C, 3, 6, n) from the coordinates'
    accelerations q̈ [rad/s²] to the part of the pass linear in them (zero rates and field): the acceleration of
    joint ``keep[0]`` (its Jacobian in the coordinates [m/rad, 1]: [m/s², rad/s²] per rad/s²) and the
    transmitted wrenches of ``keep[1]``, ``keep[2]`` (``Σ I_b J_b`` over their subtrees' bodies [kg m, kg m²]:
    [N, N m] per rad/s², from the mass matrix' ``I_b J_b``; ``ic_r`` (0, 2, 6, 6) untouched), so that
    :func:`headneck.simulation.tree_response_kernels._response_signals_source` needs no second
    pass. With ``full`` (the joint angles) ``resp`` is (C, 1, 6, n_v): the mass matrix' columns ``Ic_j S_j``
    [kg m, kg m²] (:func:`_mass_one` writes them there), and ``ic_r`` the reaction joints' composite inertias
    ``Ic_r`` [kg, kg m; kg m, kg m²]; the
    response walks the tree with them (a third of the maps' bytes, the baseline's second pass' cost avoided).
    In the coordinates the samples run 32 at a time (:mod:`headneck.simulation.tree_lanes`), with the joint angles
    one at a time (:func:`_passes_samples`)."""
    cols, ncol, plain, plain_f, sub = _pass_setup(parent, iv, g, rot0, pos0, r_local, p_local, keep)
    if not full:  # Gᵀ M G: the bodies' passes on 32 samples at once (tree_lanes._passes_lanes)
        _passes_lanes(parent, rot0, pos0, plain, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g,
                      cols, ncol, sub, joint, r_local, p_local, plain_f, keep, jw, resp, ic_r, mr, tau, twist, rot_k,
                      org_k, wrench_k, acc_k, vel_k, rot_f, org_f)
        return
    _passes_samples(parent, rot0, pos0, plain, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, full,
                    cols, ncol, sub, joint, r_local, p_local, plain_f, keep, jw, resp, ic_r, mr, tau, twist, rot_k, org_k,
                    wrench_k, acc_k, vel_k, rot_f, org_f)


def _passes_samples_source(parent, rot0, pos0, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, full,
                           joint, r_local, p_local, keep, jw, resp, ic_r, mr, tau, twist, rot_k, org_k, wrench_k, acc_k,
                           vel_k, rot_f, org_f):
    """:func:`_passes_source` one sample at a time in either mode (its arguments, units and outputs; in the
    coordinates ``ic_r`` untouched): the reference the lanes are tested against byte for byte
    (tests/test_tree_lanes.py), the code the coordinates ran before the lanes."""
    cols, ncol, plain, plain_f, sub = _pass_setup(parent, iv, g, rot0, pos0, r_local, p_local, keep)
    _passes_samples(parent, rot0, pos0, plain, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, full,
                    cols, ncol, sub, joint, r_local, p_local, plain_f, keep, jw, resp, ic_r, mr, tau, twist, rot_k, org_k,
                    wrench_k, acc_k, vel_k, rot_f, org_f)


def _pass_setup(parent, iv, g, rot0, pos0, r_local, p_local, keep):
    """What both forms of the pass prepare once per call: each joint's active coordinate columns (``cols``,
    ``ncol``: :func:`_active_columns` of ``g`` = G [1]), the plain placements of the joints (``rot0`` [1], ``pos0``
    [m]) and of the frames (``r_local`` [1], ``p_local`` [m]) (:func:`_plain_placements`), and ``sub`` (n_joints, 2):
    the joints in the subtrees of the reaction joints ``keep[1]``, ``keep[2]``."""
    nj, n = rot0.shape[0], g.shape[1]
    cols, ncol = np.empty((nj, n), np.intp), np.empty(nj, np.intp)
    _active_columns(parent, iv, g, cols, ncol)
    plain, plain_f = np.empty(nj, np.intp), np.empty(r_local.shape[0], np.intp)
    _plain_placements(rot0, pos0, plain)
    _plain_placements(r_local, p_local, plain_f)
    anc, sub = np.empty((nj, nj), np.bool_), np.empty((nj, 2), np.bool_)
    _ancestry(parent, anc)
    for j in range(nj):
        sub[j, 0], sub[j, 1] = anc[keep[1], j], anc[keep[2], j]
    return cols, ncol, plain, plain_f, sub


def _passes_samples(parent, rot0, pos0, plain, axis, iq, iv, mass, lever, inertia, has_body, th, thd, field, g, full,
                    cols, ncol, sub, joint, r_local, p_local, plain_f, keep, jw, resp, ic_r, mr, tau, twist, rot_k,
                    org_k, wrench_k, acc_k, vel_k, rot_f, org_f):
    """The per-sample loop of :func:`_passes_source` and :func:`_passes_samples_source` (their arguments and units:
    angles [rad], rates [rad/s], field [m/s²], masses [kg] and lengths [m] in; Jacobians [m/rad, 1], mass matrix
    [kg m²], torques [N m], twists [m/s, rad/s], wrenches [N, N m] out; ``cols``, ``ncol``, ``sub``, ``plain``,
    ``plain_f`` prepared by them): each joint's placement, inertia and pass in per-sample scratch."""
    nj, nv, n = rot0.shape[0], jw.shape[2], g.shape[1]
    r, x, col = np.empty((3, 3)), np.empty((6, n)), np.empty((2, 6))
    jr, ic = np.zeros((nj, 6, n)), np.zeros((nj, 6, 6))
    h, gv, zero = np.empty(6), np.empty(6), np.zeros(nv)
    rot, org, com, icw = np.empty((nj, 3, 3)), np.empty((nj, 3)), np.zeros((nj, 3)), np.zeros((nj, 3, 3))
    wrench, acc, vel = np.empty((nj, 6)), np.empty((nj, 6)), np.empty((nj, 6))
    skj = keep[0]
    for c in range(th.shape[0]):
        _kinematics_one(parent, rot0, pos0, plain, axis, iq, iv, th[c], rot, org, jw[c], r)
        _inertias_one(has_body, lever, inertia, rot, org, com, icw, r)
        if full:
            _mass_one(parent, iv, mass, has_body, com, icw, jw[c], ic, resp[c, 0], mr[c])
            for a in range(2):  # the ground (joint 0) transmits nothing: its ic row stays zero
                for i in range(6):
                    for m in range(6):
                        ic_r[c, a, i, m] = ic[keep[1 + a], i, m]
        else:  # the maps hold the whole pass (no composite inertias)
            _reduced_mass_one(parent, iv, mass, has_body, com, icw, jw[c], g, cols, ncol, jr, col, x, mr[c], sub,
                              resp[c])
            for i in range(6):  # the skull joint's Jacobian in the coordinates (zero where nothing moves it)
                for m in range(n):
                    resp[c, 0, i, m] = jr[skj, i, m]
        _rnea_one(parent, iv, mass, has_body, com, icw, jw[c], thd[c], zero, field[c], tau[c], wrench, acc, vel, h,
                  gv)
        _frames_one(rot, org, joint, r_local, p_local, plain_f, rot_f[c], org_f[c])
        for fr in range(joint.shape[0]):
            for i in range(6):
                twist[c, fr, i] = vel[joint[fr], i]
        _take_rows(keep, org, rot, org_k[c], rot_k[c])
        for a in range(keep.shape[0]):
            j = keep[a]
            for i in range(6):
                wrench_k[c, a, i] = wrench[j, i]
                acc_k[c, a, i] = acc[j, i]
                vel_k[c, a, i] = vel[j, i]


_HELPERS = ("_plain_placements", "_kinematics_one", "_inertias_one", "_spatial_inertia", "_add_up", "_active_columns",
            "_reduced_mass_one", "_mass_one", "_inertia_times", "_accelerated_one", "_rnea_one", "_frames_one",
            "_take_rows", "_ancestry", "_pass_setup")


def _bind_lanes():
    """Before a kernel of this module compiles: bind its helpers, then :func:`_passes_source`'s lanes
    (:func:`headneck.simulation.tree_lanes._passes_lanes` and its helpers, given this module's compiled ones)."""
    from . import tree_lanes

    bind_helpers(globals(), _HELPERS, inline=True)
    bind_helpers(globals(), ("_passes_samples",))  # not inlined: numba's inliner refuses its many arguments
    lanes = vars(tree_lanes)
    lanes.update({name: globals()[name] for name in tree_lanes.SCALAR_HELPERS})
    bind_helpers(lanes, tree_lanes.HELPERS, inline=True)
    bind_helpers(lanes, ("_passes_lanes",))  # not inlined: numba's inliner refuses its many arguments
    globals()["_passes_lanes"] = tree_lanes._passes_lanes


def _kernel(source):
    """``source`` compiled (:func:`headneck.compiled.lazy_kernel`), or None without numba."""
    return lazy_kernel(source, globals(), _HELPERS, inline=True, prepare=_bind_lanes)


def kinematics_kernel():
    """The compiled ``RevoluteTree.numpy`` (:func:`_kinematics_source`), or None without numba."""
    return _kernel(_kinematics_source)


def frames_kernel():
    """The compiled ``RevoluteTree.frames_numpy`` (:func:`_frames_source`), or None."""
    return _kernel(_frames_source)


def accelerated_kernel():
    """The compiled ``RevoluteTree.accelerated_numpy`` (:func:`_accelerated_source`), or None."""
    return _kernel(_accelerated_source)


def reduced_mass_matrix_kernel():
    """The compiled ``RevoluteTree.reduced_mass_matrix_numpy`` (:func:`_reduced_mass_matrix_source`), or None."""
    return _kernel(_reduced_mass_matrix_source)


def mass_matrix_kernel():
    """The compiled ``RevoluteTree.mass_matrix_numpy`` (:func:`_mass_matrix_source`), or None."""
    return _kernel(_mass_matrix_source)


def rnea_kernel():
    """The compiled ``RevoluteTree.rnea_numpy`` (:func:`_rnea_source`), or None."""
    return _kernel(_rnea_source)


def passes_kernel():
    """The compiled ``RevoluteTree.passes_numpy`` (:func:`_passes_source`), or None."""
    return _kernel(_passes_source)


def passes_samples_kernel():
    """:func:`passes_kernel` one sample at a time in either mode (:func:`_passes_samples_source`: the lanes' byte
    for byte reference, tests only), or None."""
    return _kernel(_passes_samples_source)
