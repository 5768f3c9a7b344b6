"""The OpenSim bushings (BushingForce) as a force contributor: the moment of the deflection
[N m] and its partials.
"""

from __future__ import annotations

import numpy as np

from ..dynamics import kernels
from ..errors import SingularConfigurationError
from ..dynamics.contributor import BlockLoads, read_only, reused_block_array
from ..dynamics.fused import CompiledTerm
from ..dynamics.partials import Partials, cross

__all__ = ['Bushings', 'bushing_deflection', 'bushing_moment']


#: A bushing whose middle Euler angle has |cos| below this is at gimbal lock (within 0.06 deg of
#: ±90 deg): N = 1/cos(b) there exceeds 1000 and the equations are numerically singular.
GIMBAL_LOCK_COS = 1e-3


def _dn_body_xyz(angles):
    """``∂N/∂q_b`` of :func:`_n_body_xyz`: (n, 3, 3, 3), last axis the angle (a, b, c)."""
    b, c = angles[:, 1], angles[:, 2]
    cb, sb, cc, sc = np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    dn = np.zeros((len(b), 3, 3, 3))
    # ∂/∂b: d(1/cb) = sb/cb², d(sb/cb) = 1/cb²
    dn[:, 0, 0, 1] = cc * sb / cb ** 2
    dn[:, 0, 1, 1] = -sc * sb / cb ** 2
    dn[:, 2, 0, 1] = -cc / cb ** 2
    dn[:, 2, 1, 1] = sc / cb ** 2
    # ∂/∂c
    dn[:, 0, 0, 2] = -sc / cb
    dn[:, 0, 1, 2] = -cc / cb
    dn[:, 1, 0, 2] = cc
    dn[:, 1, 1, 2] = -sc
    dn[:, 2, 0, 2] = sb * sc / cb
    dn[:, 2, 1, 2] = sb * cc / cb
    return dn


def _euler_xyz_body_fixed(r):
    """Body-fixed X-Y-Z angles (a, b, c) of rotations R = Rx(a) Ry(b) Rz(c), each (n, 3, 3) [rad]."""
    a = np.arctan2(-r[:, 1, 2], r[:, 2, 2])
    b = np.arcsin(np.clip(r[:, 0, 2], -1.0, 1.0))
    c = np.arctan2(-r[:, 0, 1], r[:, 0, 0])
    return np.stack([a, b, c], axis=1)


def _n_body_xyz(angles):
    """Simbody's N for body-fixed XYZ angles in the body frame: q̇ = N ω_B; (n, 3, 3)."""
    b, c = angles[:, 1], angles[:, 2]
    cb, sb, cc, sc = np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    n = np.zeros((len(b), 3, 3))
    n[:, 0, 0] = cc / cb
    n[:, 0, 1] = -sc / cb
    n[:, 1, 0] = sc
    n[:, 1, 1] = cc
    n[:, 2, 0] = -sb * cc / cb
    n[:, 2, 1] = sb * sc / cb
    n[:, 2, 2] = 1.0
    return n


def bushing_deflection(rot1, rot2):
    """OpenSim BushingForce rotational deflection: X-Y-Z body-fixed angles of frame2 in frame1 [rad]."""
    return _euler_xyz_body_fixed(np.einsum("nji,njk->nik", rot1, rot2))


def bushing_moment(rot1, rot2, omega_rel, k, d):
    """The bushing law (the one numpy form; its one compiled form
    :func:`headneck.dynamics._compiled_bushing.bushing_moment_core`, called by
    :func:`headneck.dynamics.kernels.bushing_torques` and :func:`block_kernel`):
    deflection ``q_b`` (X-Y-Z body-fixed angles of frame2 in frame1), its rate ``q̇_b = N(q_b) R_2ᵀ ω_12``,
    generalized forces ``f = −K q_b − D q̇_b`` and the moment ``R_2 Nᵀ f`` on frame2 (its opposite on
    frame1), leading axes broadcast.

    Parameters
    ----------
    rot1, rot2 : (..., 3, 3)
        Ground-from-frame rotations of frame1 and frame2.
    omega_rel : (..., 3)
        ``ω_2 − ω_1`` [rad/s], ground frame.
    k, d : (..., 3)
        Stiffness [N m/rad] and damping [N m s/rad] per axis.

    Returns
    -------
    (q_b (..., 3) [rad], N (..., 3, 3), moment (..., 3) [N m] on frame2, ground frame)
    """
    shape = rot1.shape[:-2]
    r1, r2 = rot1.reshape(-1, 3, 3), rot2.reshape(-1, 3, 3)
    qb = bushing_deflection(r1, r2)
    w2 = np.einsum("nji,nj->ni", r2, np.asarray(omega_rel).reshape(-1, 3))
    nmat = _n_body_xyz(qb)
    f = (-np.broadcast_to(k, shape + (3,)).reshape(-1, 3) * qb
         - np.broadcast_to(d, shape + (3,)).reshape(-1, 3) * np.einsum("nij,nj->ni", nmat, w2))
    m_g = np.einsum("nij,nj->ni", r2, np.einsum("nji,nj->ni", nmat, f))
    return qb.reshape(shape + (3,)), nmat.reshape(shape + (3, 3)), m_g.reshape(shape + (3,))


_moment_core = None  # the per-bushing law _block_source calls, set by block_kernel() before numba compiles it


def block_kernel():
    """The compiled twin of :func:`bushing_moment` and :func:`wall_numpy` over a block of output samples
    (:func:`_block_source`: the per-bushing law it calls is the one the right-hand side's kernel calls,
    :func:`headneck.dynamics._compiled_bushing.bushing_moment_core`), or None with the compiled kernels off."""
    if not kernels.available():
        return None
    from ..compiled import lazy_kernel
    from ..dynamics import _compiled_bushing

    globals()["_moment_core"] = _compiled_bushing.bushing_moment_core
    return lazy_kernel(_block_source, globals())


def wall_numpy(moment, b1, b2, n_bodies):
    """The bushings' body wrenches (C, n_bodies, 6) [N m in the moment rows 3:6, zero forces] from their
    moments on frame2 ``moment`` (C, n_bushings, 3) [N m] (ground frame, :func:`bushing_moment`): ``+moment``
    on each frame2's body ``b2``, ``−moment`` on its frame1's ``b1``."""
    pair = np.zeros((n_bodies, len(b1)))
    np.add.at(pair, (b2, np.arange(len(b1))), 1.0)
    np.add.at(pair, (b1, np.arange(len(b1))), -1.0)
    w = np.zeros((len(moment), n_bodies, 6))
    w[:, :, 3:] = pair @ moment
    return w


def _block_source(rot, twist, b1, b2, k, d, cos_b, w):
    """Compiled twin of :func:`bushing_moment` then :func:`wall_numpy`: for each sample ``s`` and bushing ``i``
    (frames ``b1[i]``, ``b2[i]`` of ``rot`` (C, n_bodies, 3, 3) with the twists ``twist`` (C, n_bodies, 6)
    [m/s, rad/s]; ``k`` [N m/rad], ``d`` [N m s/rad]) the cosine of the middle deflection angle ``cos_b[s, i]``
    and its moment on frame2 [N m] (ground frame) added to frame2's body and subtracted from frame1's in
    ``w`` (C, n_bodies, 6) (every entry written): each body's moment the sum of its bushings' in their order (a
    HYOID body is frame2 of one bushing and frame1 of the next, so its one sum ``m_2 − m_1`` rounds as the
    numpy product's does)."""
    g = np.empty(3)
    for s in range(rot.shape[0]):
        rs, ws = rot[s], w[s]
        for b in range(ws.shape[0]):
            for m in range(6):
                ws[b, m] = 0.0
        for i in range(b1.shape[0]):
            p, q = b1[i], b2[i]
            cos_b[s, i], g[0], g[1], g[2] = _moment_core(rs, p, q, twist[s, q, 3] - twist[s, p, 3],
                                                         twist[s, q, 4] - twist[s, p, 4],
                                                         twist[s, q, 5] - twist[s, p, 5], k, d, i)
            for m in range(3):
                ws[q, 3 + m] += g[m]
                ws[p, 3 + m] -= g[m]


class Bushings:
    """OpenSim's BushingForce (Simbody LinearBushing) with rotational stiffness and damping only.

    The deflection ``q_b`` is the X-Y-Z body-fixed Euler angles of frame2 in frame1 and its rate
    ``q̇_b = N(q_b) ω_12`` with ω_12 the angular velocity of frame2 relative to frame1 in frame2;
    the generalized forces ``f = −K q_b − D q̇_b`` act on frame2 as the moment ``R_2 Nᵀ f`` (and the
    opposite on frame1), so the elastic part is −∂V/∂θ of ``V = ½ Σ k_i q_b,i²``.

    Stiffness [N m/rad] and damping [N m s/rad] per axis come from ``bushings.csv``.
    """

    n_states = 0

    def __init__(self, model, *, stiffness_scale=1.0, damping_scale=1.0):
        recs = model.bushing_records
        bidx = {b: i for i, b in enumerate(model.body_names)}
        self.names = tuple(r["name"] for r in recs)
        self.b1 = np.array([bidx[r["frame1"]] for r in recs], dtype=int)
        self.b2 = np.array([bidx[r["frame2"]] for r in recs], dtype=int)
        self.k = stiffness_scale * np.array([[float(r[f"k_{a}"]) for a in "xyz"] for r in recs])
        self.d = damping_scale * np.array([[float(r[f"d_{a}"]) for a in "xyz"] for r in recs])
        self._compiled = kernels.available()
        self._tau = np.empty(model.pin_model.nv)
        self._cos_b = np.ones(len(recs))
        self._act = None  # each bushing's joints (those moving one frame and not the other), on first use

    def __call__(self, snap, state):
        if self._compiled:
            kernels.bushing_torques(snap.rot, snap.jac, self.b1, self.b2, self.k, self.d, snap.theta_dot,
                                    self._tau, self._cos_b)
            self._check_lock(snap.t)
            return self._tau, None
        return self.torques_numpy(snap)

    def compiled_term(self):
        """The ``"bushings"`` form of :meth:`__call__` for the compiled right-hand side
        (:mod:`headneck.dynamics.fused`; the gimbal-lock check after it), or None with numba off."""
        if not self._compiled:
            return None
        return CompiledTerm("bushings", (self.b1, self.b2, self.k, self.d, self._cos_b), done=self._check_lock)

    def _check_lock(self, t, lowest=None):
        """Raise at gimbal lock (``lowest``: the smallest cosine of the middle angles when the caller has it)."""
        if (self._cos_b.min() if lowest is None else lowest) < GIMBAL_LOCK_COS:
            self._gimbal_lock(np.argmin(self._cos_b), t)

    def _gimbal_lock(self, i, t):
        raise SingularConfigurationError(
            f"bushing '{self.names[i]}' reached gimbal lock at t = {t:.6g} s: its middle (Y) X-Y-Z "
            f"deflection angle is within {90 - np.degrees(np.arccos(GIMBAL_LOCK_COS)):.2f} deg of ±90 deg, "
            "where OpenSim's BushingForce is singular; the coupled model has left any physiological range "
            "(try coupling = \"free\" with ligaments, or a smaller impact)", t=t, reason="bushing gimbal lock")

    def _moment(self, t, rot, omega_rel):
        """:func:`bushing_moment` of every bushing, stopping at gimbal lock (with the bushing's name)."""
        qb, _, m_g = bushing_moment(rot[..., self.b1, :, :], rot[..., self.b2, :, :], omega_rel, self.k, self.d)
        self._check_gimbal(t, np.cos(qb[..., 1]).reshape(-1, len(self.b1)))
        return m_g

    def _check_gimbal(self, t, cos_b):
        """Stop at the first sample (times ``t`` [s]) whose bushing is at gimbal lock; ``cos_b`` (C, n) of
        the middle deflection angles; none: nothing to check)."""
        if cos_b.size and cos_b.min() < GIMBAL_LOCK_COS:
            c = int(np.argmax(cos_b.min(axis=1) < GIMBAL_LOCK_COS))
            self._gimbal_lock(int(np.argmin(cos_b[c])), float(np.atleast_1d(t)[c]))

    def torques_numpy(self, snap):
        """:meth:`__call__` in numpy (the reference the compiled kernel is tested against)."""
        jw_rel = snap.jac[self.b2, 3:, :] - snap.jac[self.b1, 3:, :]  # (nb, 3, n_theta)
        m_g = self._moment(snap.t, snap.rot, jw_rel @ snap.theta_dot)
        return np.einsum("nij,ni->j", jw_rel, m_g), None

    def loads(self, snap, state):
        """The bushing moments: ``R_2 Nᵀ f`` on frame2's body and its opposite on frame1's."""
        jw_rel = snap.jac[self.b2, 3:, :] - snap.jac[self.b1, 3:, :]
        m_g = self._moment(snap.t, snap.rot, jw_rel @ snap.theta_dot)
        w = np.zeros((len(snap.rot), 6))
        np.add.at(w[:, 3:], self.b2, m_g)
        np.add.at(w[:, 3:], self.b1, -m_g)
        return w, None

    def block_loads(self, block, own_states):
        """:meth:`loads` on a block of samples (:class:`~headneck.dynamics.contributor.BlockLoads`): the
        moments and their body wrenches in one compiled call (:func:`block_kernel`; into arrays reused from block to
        block, :func:`~headneck.dynamics.contributor.reused_block_array`), or :func:`bushing_moment` and
        :func:`wall_numpy` over the block."""
        tw = block.twist
        nb = block.rot.shape[1]
        kernel = block_kernel()
        if kernel is None:
            m_g = self._moment(block.t, block.rot, tw[:, self.b2, 3:] - tw[:, self.b1, 3:])  # (C, n_bushings, 3)
            return BlockLoads(None, wall_numpy(m_g, self.b1, self.b2, nb), None)
        nc = len(block.t)
        cos_b = reused_block_array(self, "cos_b", (nc, len(self.b1)))
        w = reused_block_array(self, "body_wrenches", (nc, nb, 6))  # every entry written
        kernel(np.ascontiguousarray(block.rot), np.ascontiguousarray(tw), self.b1, self.b2,
               np.ascontiguousarray(self.k, dtype=float), np.ascontiguousarray(self.d, dtype=float), cos_b, w)
        self._check_gimbal(block.t, cos_b)
        return BlockLoads(None, read_only(w), None)

    def partials(self, snap, state):
        """Analytic ``∂τ/∂θ``, ``∂τ/∂θ̇`` of ``τ = Bᵀ f`` with ``B = N C``, ``C = R_2ᵀ J_ω,rel``,
        ``B = ∂q_b/∂θ``.

        On the chain, ``∂ω_i/∂θ_j = ω_j × ω_i`` for a strict ancestor ``j`` of ``i`` and
        ``∂R_2/∂θ_j = [ω_j]× R_2`` for ``j`` supporting frame2, so column ``i`` of ``C`` changes by
        ``R_2ᵀ (ω_j × ω_i) e_ij`` with ``e_ij = m_i (anc_ji − s2_j)``, ``m_i = s2_i − s1_i``; and
        ``∂N/∂θ_j = Σ_m ∂N/∂q_b,m B_mj``. Contracted with the generalized force ``f`` (or ``θ̇``),
        every term is a 3 × n or n × n product:

            Σ_k f_k ∂B_ki/∂θ_j = (Cᵀ Q B)_ij + ω_i · (R_2 Nᵀ f × ω_j) e_ij,   Q_lm = Σ_k f_k ∂N_kl/∂q_b,m.
        """
        if self._compiled:
            if self._act is None:
                self._act, self._n_act = kernels.relative_joints(snap.support, self.b1, self.b2)
            n = snap.jac_world.shape[1]
            tau_th, tau_thd = np.empty((n, n)), np.empty((n, n))
            kernels.bushing_partials(snap.rot, snap.jac_world, snap.support, snap.ancestor, self.b1, self.b2,
                                     self._act, self._n_act, self.k, self.d, snap.theta_dot, tau_th, tau_thd)
            return Partials(tau_theta=tau_th, tau_theta_dot=tau_thd)
        return self.partials_numpy(snap)

    def partials_numpy(self, snap):
        """:meth:`partials` in numpy (the reference the compiled kernel is tested against)."""
        r1, r2 = snap.rot[self.b1], snap.rot[self.b2]
        qb = bushing_deflection(r1, r2)
        jrel = snap.jac[self.b2, 3:, :] - snap.jac[self.b1, 3:, :]  # (nb, 3, n)
        c = np.einsum("nji,njk->nik", r2, jrel)
        nmat = _n_body_xyz(qb)
        dn = _dn_body_xyz(qb)  # (nb, k, l, m)
        bm = nmat @ c  # (nb, 3, n)
        thd = snap.theta_dot
        f = -self.k * qb - self.d * (bm @ thd)
        om = snap.jac_world[3:]  # (3, n) joint axes
        n = om.shape[1]
        s2 = snap.support[self.b2]
        m = s2 - snap.support[self.b1]
        anc_t = snap.ancestor.T - np.eye(n)  # [i, j] = 1 for j a strict ancestor of i
        e = m[:, :, None] * (anc_t[None] - s2[:, None, :])  # (nb, i, j)

        def contracted(fv):
            """Σ_k fv_k ∂B_ki/∂θ_j for one force vector per bushing: (nb, n, n)."""
            q = np.einsum("nk,nklm->nlm", fv, dn)
            mg = np.einsum("nij,nj->ni", r2, np.einsum("nji,nj->ni", nmat, fv))  # R_2 Nᵀ fv
            mxw = cross(mg[:, :, None], om[None], axis=1)  # (nb, 3, n): mg × ω_j
            return np.swapaxes(c, 1, 2) @ (q @ bm) + (om.T[None] @ mxw) * e

        # ∂(B θ̇)/∂θ_j: the same terms contracted with θ̇ instead of f
        w = c @ thd  # (nb, 3): relative angular velocity in frame2
        rw = np.einsum("nklm,nl->nkm", dn, w)
        z = np.einsum("ki,nij->nkj", om, e * thd[None, :, None])  # Σ_i ω_i e_ij θ̇_i
        wz = cross(om[None], z, axis=1)  # ω_j × z_j
        dbv = rw @ bm + nmat @ np.einsum("nlk,nlj->nkj", r2, wz)  # (nb, 3, n)
        df = -self.k[:, :, None] * bm - self.d[:, :, None] * dbv
        tau_th = contracted(f).sum(axis=0) + np.einsum("nki,nkj->ij", bm, df)
        tau_thd = -np.einsum("nki,nk,nkj->ij", bm, self.d, bm)
        return Partials(tau_theta=tau_th, tau_theta_dot=tau_thd)

    def potential_energy(self, snap):
        """Elastic energy ½ Σ k q_b² [J]."""
        qb = bushing_deflection(snap.rot[self.b1], snap.rot[self.b2])
        return 0.5 * float(np.sum(self.k * qb * qb))
