"""The compiled kernel after the loads of :mod:`headneck.simulation.tree_dynamics`
(:func:`response_signals_kernel`: the loads' generalized forces, the reduced solve, the pass at the
accelerations (the pass at zero accelerations of :func:`headneck.simulation.tree_kernels.passes_kernel` plus
its maps from q̈, formed with the mass matrix: no second pass over the tree) and the head and neck signals of
:mod:`headneck.simulation.neck_signals`, keeping only the signals (C, 28); in the coordinates the Cholesky
factor and solves run on 32 samples at once, :func:`_response_lanes`: the same operations per sample, the same bits). Split from
:mod:`headneck.simulation.tree_kernels`, whose tree helpers (``_add_up``, ``_ancestry``) it compiles and
calls; numba compiles it on first use (:func:`headneck.compiled.lazy_kernel`), and without numba the numpy
twin ``RevoluteTree.response_signals_numpy`` runs instead.
Conventions (spatial vectors in the ground frame about the ground origin, linear part first; Featherstone
2008, *Rigid Body Dynamics Algorithms*, Springer, §2.13 and chapters 5-6): the module docstring of
:mod:`headneck.simulation.tree_dynamics`.
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import bind_helpers, enabled, lazy_kernel
from .tree_kernels import _add_up, _ancestry
from .tree_lanes import LANES

__all__ = ["response_signals_kernel", "response_samples_kernel"]


def _g_times(g, x, out, transposed):
    """``out = Gᵀ x`` (``transposed``) or ``G x``, G's zeros skipped (``g`` [1]: ``out`` in ``x``'s unit)."""
    nv, n = g.shape[0], g.shape[1]
    for r in range(n if transposed else nv):
        s = 0.0
        for k in range(nv if transposed else n):
            gk = g[k, r] if transposed else g[r, k]
            if gk != 0.0:
                s += gk * x[k]
        out[r] = s


def _generalized_forces_one(parent, iv, jw, joint, walls, tau0, g, c, bw, wj, tau, y):
    """Sample ``c``'s body wrenches ``bw`` (n_bodies, 6) [N, N m] (the ``walls`` added in order), their sums over
    each joint's subtree ``wj`` [N, N m], the generalized forces ``tau = tau0 + Σ_j S_jᵀ W_j`` [N m] (``S_j`` the
    WORLD Jacobian's columns ``jw`` [m/rad, 1]) and ``y = Gᵀ τ`` [N m per coordinate unit] (``g`` = G [1])."""
    nj = parent.shape[0]
    for b in range(joint.shape[0]):
        for i in range(6):
            bw[b, i] = 0.0
    for wall in walls:
        for b in range(joint.shape[0]):
            for i in range(6):
                bw[b, i] += wall[c, b, i]
    for j in range(nj):
        for i in range(6):
            wj[j, i] = 0.0
    for b in range(joint.shape[0]):
        for i in range(6):
            wj[joint[b], i] += bw[b, i]
    _add_up(parent, wj)
    for j in range(1, nj):
        k = iv[j - 1]
        s = tau0[c, k]
        for i in range(6):
            s += jw[c, i, k] * wj[j, i]
        tau[k] = s
    _g_times(g, tau, y, True)


def _response_signals_source(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, full, ic_r, rot_k, org_k, wrench_k,
                             acc_k, vel_k, field, a_t1, subtree, sk_r, sk_p, com_local, out):
    """Compiled twin of ``RevoluteTree.response_signals_numpy`` (its arguments and units): per sample the
    generalized forces ``τ = tau0 + Σ_j S_jᵀ W_j`` [N m] (``tau0`` [N m]; ``S_j`` the columns of the WORLD
    Jacobian ``jw`` [m/rad, 1]) with ``W_j`` the body wrenches [N, N m] summed over joint ``j``'s subtree
    (``joint``: each body's joint), the body wrenches the sum of the contributors' ``walls`` (a tuple of
    (C, n_bodies, 6) arrays [N, N m], added in order per sample: no block-sized sum array), the reduced solve
    ``mr q̈ = Gᵀ τ`` (``mr`` [kg m²], ``g`` = G [1], q̈ [rad/s²]; Cholesky; NaN when ``mr`` is not positive
    definite), the pass at q̈ as ``_passes_source``'s pass at zero accelerations (``wrench_k`` [N, N m],
    ``acc_k`` [m/s², rad/s²]) plus its maps ``resp`` times q̈ (with ``full``, the joint angles' columns
    ``Ic_k S_k`` [kg m, kg m²] times q̈_k over the joints below each reaction joint plus its composite inertia
    ``ic_r`` [kg, kg m; kg m, kg m²] times its own acceleration ``Σ S_k q̈_k`` [m/s², rad/s²] over its support,
    and the skull joint's acceleration from ``jw`` over its support), then the head and neck signals
    (:func:`headneck.simulation.neck_signals._signals_one`, in its units) into ``out`` (C, 28) from
    ``_passes_source``'s rows of the joints ``keep`` = (skull joint, upper neck, lower neck, T1's joint)."""
    if not full:  # in the coordinates: the samples LANES at a time (_response_lanes)
        _response_lanes(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, rot_k, org_k, wrench_k, acc_k, vel_k,
                        field, a_t1, subtree, sk_r, sk_p, com_local, out)
        return
    _response_samples(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, full, ic_r, rot_k, org_k, wrench_k,
                      acc_k, vel_k, field, a_t1, subtree, sk_r, sk_p, com_local, out)


def _response_samples_source(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, full, ic_r, rot_k, org_k, wrench_k,
                             acc_k, vel_k, field, a_t1, subtree, sk_r, sk_p, com_local, out):
    """:func:`_response_signals_source` one sample at a time in either mode (its arguments, units and output): the
    reference the lanes are tested against byte for byte (tests/test_tree_lanes.py), the code the coordinates ran
    before the lanes."""
    _response_samples(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, full, ic_r, rot_k, org_k, wrench_k,
                      acc_k, vel_k, field, a_t1, subtree, sk_r, sk_p, com_local, out)


def _response_samples(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, full, ic_r, rot_k, org_k, wrench_k,
                      acc_k, vel_k, field, a_t1, subtree, sk_r, sk_p, com_local, out):
    """The per-sample loop of :func:`_response_signals_source` and :func:`_response_samples_source` (their arguments,
    units and output)."""
    nj, nv, n = parent.shape[0], jw.shape[2], g.shape[1]
    wj, tau, y, low, qdd = np.empty((nj, 6)), np.empty(nv), np.empty(n), np.empty((n, n)), np.empty(n)
    f_up, f_lo, acs = np.empty(6), np.empty(6), np.empty(6)
    v, r_sk, w = np.empty(24), np.empty((3, 3)), np.empty(6)
    bw = np.empty((joint.shape[0], 6))
    anc = np.empty((nj, nj), np.bool_)
    _ancestry(parent, anc)
    for c in range(tau0.shape[0]):
        _generalized_forces_one(parent, iv, jw, joint, walls, tau0, g, c, bw, wj, tau, y)
        if _cholesky(mr[c], low):
            _cholesky_solve(low, y, qdd)
        else:
            for m in range(n):
                qdd[m] = np.nan
        rc = resp[c]
        if full:  # the pass at q̈ walked over the tree: S_k θ̈_k on the supports, Ic_k S_k θ̈_k below
            for i in range(6):
                acs[i], f_up[i], f_lo[i] = acc_k[c, 0, i], wrench_k[c, 1, i], wrench_k[c, 2, i]
            a = keep[0]
            while a > 0:
                k = iv[a - 1]
                for i in range(6):
                    acs[i] += jw[c, i, k] * qdd[k]
                a = parent[a]
            for r in range(2):
                jr, fr = keep[1 + r], (f_up if r == 0 else f_lo)
                for i in range(6):
                    w[i] = 0.0
                a = jr
                while a > 0:  # joint r's own acceleration, through its composite inertia
                    k = iv[a - 1]
                    for i in range(6):
                        w[i] += jw[c, i, k] * qdd[k]
                    a = parent[a]
                for i in range(6):
                    s0 = 0.0
                    for m in range(6):
                        s0 += ic_r[c, r, i, m] * w[m]
                    fr[i] += s0
                for j in range(jr + 1, nj):  # a descendant has a higher index
                    if anc[jr, j]:
                        k = iv[j - 1]
                        for i in range(6):
                            fr[i] += rc[0, i, k] * qdd[k]
        else:
            for i in range(6):  # the pass at q̈: at zero plus its part linear in q̈
                s0, s1, s2 = acc_k[c, 0, i], wrench_k[c, 1, i], wrench_k[c, 2, i]
                for m in range(n):
                    qm = qdd[m]
                    s0 += rc[0, i, m] * qm
                    s1 += rc[1, i, m] * qm
                    s2 += rc[2, i, m] * qm
                acs[i], f_up[i], f_lo[i] = s0, s1, s2
        _signals_one(rot_k[c, 0], org_k[c, 0], org_k[c, 1], org_k[c, 2], rot_k[c, 3], f_up, f_lo, acs, vel_k[c, 0],
                     bw, field[c], a_t1[c], subtree, sk_r, sk_p, com_local, out[c], v, r_sk, w)


def _response_lanes(parent, iv, jw, joint, walls, tau0, mr, g, keep, resp, rot_k, org_k, wrench_k, acc_k, vel_k,
                    field, a_t1, subtree, sk_r, sk_p, com_local, out):
    """:func:`_response_signals_source` in the coordinates (its arguments, units and output), the samples
    :data:`~headneck.simulation.tree_lanes.LANES` at a time: each sample's generalized forces [N m] and ``Gᵀ τ``
    as before, the Cholesky factor of ``mr`` and the two solves on the lanes (each sample's numbers in the last axis:
    loops over independent samples, the square roots' and divisions' latencies overlapped; a lane whose ``mr`` is not
    positive definite gets NaN; ``mr`` [kg m²], q̈ [rad/s²]), each lane doing the one-sample code's operations in
    its order (the same bits), then each sample's pass at q̈ (wrenches [N, N m], the skull joint's acceleration
    [m/s², rad/s²]) and signals as before."""
    nj, nv, n, nb, nc, L = parent.shape[0], jw.shape[2], g.shape[1], joint.shape[0], tau0.shape[0], LANES
    bw, wj, tau, y = np.empty((L, nb, 6)), np.empty((nj, 6)), np.empty(nv), np.empty(n)
    y_l, low, qdd, a = np.empty((n, L)), np.empty((n, n, L)), np.empty((n, L)), np.empty((n, n, L))
    ok, s = np.empty(L, np.bool_), np.empty(L)
    f_up, f_lo, acs = np.empty(6), np.empty(6), np.empty(6)
    v, r_sk, w = np.empty(24), np.empty((3, 3)), np.empty(6)
    for c0 in range(0, nc, L):
        for l in range(L):  # each sample's generalized forces (the lanes past the end repeat the last sample)
            c = min(c0 + l, nc - 1)
            _generalized_forces_one(parent, iv, jw, joint, walls, tau0, g, c, bw[l], wj, tau, y)
            for i in range(n):
                y_l[i, l] = y[i]
                for m in range(i + 1):  # the lower triangle (what _cholesky reads)
                    a[i, m, l] = mr[c, i, m]
        for l in range(L):  # _cholesky on the lanes
            ok[l] = True
        for j in range(n):
            for l in range(L):
                s[l] = a[j, j, l]
            for k in range(j):
                for l in range(L):
                    s[l] -= low[j, k, l] * low[j, k, l]
            for l in range(L):
                ok[l] = ok[l] and s[l] > 0.0
                low[j, j, l] = math.sqrt(s[l]) if s[l] > 0.0 else 1.0  # (a failed lane's numbers are dropped)
            for i in range(j + 1, n):
                for l in range(L):
                    s[l] = a[i, j, l]
                for k in range(j):
                    for l in range(L):
                        s[l] -= low[i, k, l] * low[j, k, l]
                for l in range(L):
                    low[i, j, l] = s[l] / low[j, j, l]
        for i in range(n):  # _cholesky_solve(low, y, qdd) on the lanes
            for l in range(L):
                s[l] = y_l[i, l]
            for k in range(i):
                for l in range(L):
                    s[l] -= low[i, k, l] * qdd[k, l]
            for l in range(L):
                qdd[i, l] = s[l] / low[i, i, l]
        for i in range(n - 1, -1, -1):
            for l in range(L):
                s[l] = qdd[i, l]
            for k in range(i + 1, n):
                for l in range(L):
                    s[l] -= low[k, i, l] * qdd[k, l]
            for l in range(L):
                qdd[i, l] = s[l] / low[i, i, l]
        for l in range(min(L, nc - c0)):
            c = c0 + l
            rc = resp[c]
            for i in range(6):  # the pass at q̈: at zero plus its part linear in q̈
                s0, s1, s2 = acc_k[c, 0, i], wrench_k[c, 1, i], wrench_k[c, 2, i]
                for m in range(n):
                    qm = qdd[m, l] if ok[l] else np.nan
                    s0 += rc[0, i, m] * qm
                    s1 += rc[1, i, m] * qm
                    s2 += rc[2, i, m] * qm
                acs[i], f_up[i], f_lo[i] = s0, s1, s2
            _signals_one(rot_k[c, 0], org_k[c, 0], org_k[c, 1], org_k[c, 2], rot_k[c, 3], f_up, f_lo, acs, vel_k[c, 0],
                         bw[l], field[c], a_t1[c], subtree, sk_r, sk_p, com_local, out[c], v, r_sk, w)


#: the module-level functions :func:`_response_signals_source` calls (compiled with it; the Cholesky factorization
#: and solve of the compiled right-hand side, :mod:`headneck.dynamics._compiled_solve`, as inlined copies)
_HELPERS = ("_add_up", "_ancestry", "_g_times", "_cholesky", "_cholesky_solve", "_generalized_forces_one")


def _bind_signals():
    """Bind the compiled head and neck signals of one sample (:func:`headneck.simulation.neck_signals._signals_one`,
    and what it calls, in its module) for :func:`_response_signals_source`'s compilation."""
    from . import neck_signals

    bind_helpers(vars(neck_signals), neck_signals.HELPERS, inline=True)
    globals()["_signals_one"] = neck_signals._signals_one
    bind_helpers(globals(), _HELPERS, inline=True)
    bind_helpers(globals(), ("_response_lanes", "_response_samples"))  # not inlined: too many arguments to inline


def response_signals_kernel():
    """The compiled ``RevoluteTree.response_signals_numpy`` (:func:`_response_signals_source`), or None."""
    return _kernel(_response_signals_source)


def response_samples_kernel():
    """:func:`response_signals_kernel` one sample at a time in either mode (:func:`_response_samples_source`: the
    lanes' byte for byte reference, tests only), or None."""
    return _kernel(_response_samples_source)


def _kernel(source):
    """``source`` compiled with its helpers (:func:`headneck.compiled.lazy_kernel`), or None without numba."""
    if not enabled():
        return None
    if "_cholesky" not in globals():
        from ..dynamics._compiled_solve import cholesky, cholesky_solve

        globals().update(_cholesky=cholesky.py_func, _cholesky_solve=cholesky_solve.py_func)
    return lazy_kernel(source, globals(), _HELPERS, inline=True, prepare=_bind_signals)
