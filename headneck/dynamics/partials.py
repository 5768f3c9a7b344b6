"""Partial derivatives of the generalized forces, for the analytic Jacobian of the right-hand side.

Every force contributor of :mod:`headneck.dynamics` may state its partials with

    contributor.partials(snapshot, own_state) -> Partials

(all in joint space, ``θ`` [rad], ``θ̇`` [rad/s]); :meth:`headneck.dynamics.HeadNeckSystem.jacobian`
sums them with Pinocchio's inverse-dynamics derivatives. This module holds the shared geometry:

* the *geometric stiffness* of forces fixed in the ground frame at body points,
  ``K(f) = Σ_p ∂(J_pᵀ f_p)/∂θ`` (the Hessian of ``Σ_p f_p · p(θ)``). On a chain of revolute joints
  with world axes ``ω_i`` the point Jacobian columns are ``J_i = ω_i × (p − o_i)`` and
  ``∂J_i/∂θ_j = ω_a × J_b`` with ``a = min(i, j)``, ``b = max(i, j)`` (the ancestor and the
  descendant), both joints supporting the point. Writing ``J_b = v0_b + ω_b × p`` (Pinocchio's world
  Jacobian) and summing the points of one body with ``F = Σ f_p`` and ``P = Σ f_p p_pᵀ``:

      K_ab = (F × ω_a) · v0_b + ω_bᵀ P ω_a − tr(P) (ω_a · ω_b),      a ≤ b;

* the Hessians of *line elements* (muscle paths, ligaments): a length ``l = Σ_s |p_to − p_from|`` over
  straight segments has ``∂l/∂θ = Σ_s u_sᵀ D_s`` with ``D_s = J_to − J_from`` and

      ∂²l/∂θ² = Σ_s D_sᵀ (I − u_s u_sᵀ) D_s / l_s + K(g),     g_p = ∂l/∂p (sum of ± unit vectors).

Joint angles on one chain are ordered ancestor first (Pinocchio's joint order), which the
formulas use to tell ``a`` from ``b``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import kernels

__all__ = ["Partials", "point_jacobians", "fixed_force_stiffness", "LinePaths", "line_geometry", "cross"]


def cross(a, b, axis=-1, out=None):
    """Cross product of broadcastable arrays whose 3 components lie along ``axis`` (the project's one
    cross-product helper; np.cross's axis bookkeeping costs several times more at these sizes), in their unit's
    product; into ``out`` (the result's shape, any strides) when given, with the same operations."""
    a0, a1, a2 = np.moveaxis(np.asarray(a, float), axis, 0)  # views
    b0, b1, b2 = np.moveaxis(np.asarray(b, float), axis, 0)
    if out is None:
        return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=axis)
    o0, o1, o2 = np.moveaxis(out, axis, 0)
    np.subtract(a1 * b2, a2 * b1, out=o0)
    np.subtract(a2 * b0, a0 * b2, out=o1)
    np.subtract(a0 * b1, a1 * b0, out=o2)
    return out


@dataclass
class Partials:
    """A contributor's partial derivatives (joint space; any entry None means zero).

    Attributes
    ----------
    tau_theta : (n_theta, n_theta) [N m/rad]
        ``∂τ/∂θ``.
    tau_theta_dot : (n_theta, n_theta) [N m s/rad]
        ``∂τ/∂θ̇``.
    tau_state : (n_theta, n_s)
        ``∂τ/∂s`` of the contributor's own states ``s`` [N m per state unit].
    xdot_theta, xdot_theta_dot : (n_s, n_theta)
        ``∂ṡ/∂θ`` [state unit/s per rad], ``∂ṡ/∂θ̇`` [state unit per rad].
    xdot_state : (n_s, n_s)
        ``∂ṡ/∂s`` [1/s].
    xdot_state_entries : (rows, cols, values), optional
        ``∂ṡ/∂s`` [1/s] given by its non-zero entries instead (indices into the contributor's states;
        each (row, col) at most once: entries are assigned, not summed).
    """

    tau_theta: Optional[np.ndarray] = None
    tau_theta_dot: Optional[np.ndarray] = None
    tau_state: Optional[np.ndarray] = None
    xdot_theta: Optional[np.ndarray] = None
    xdot_theta_dot: Optional[np.ndarray] = None
    xdot_state: Optional[np.ndarray] = None
    xdot_state_entries: Optional[tuple] = None


def point_jacobians(snap, bodies, points):
    """World point Jacobians ``∂p/∂θ`` [m/rad] of ground-frame points fixed on bodies.

    Parameters
    ----------
    snap : headneck.dynamics.Snapshot
    bodies : (k,) int
        Body index (``model.body_names``) of each point.
    points : (k, 3)
        Ground-frame positions [m].

    Returns
    -------
    (k, 3, n_theta) ``v0 + ω × p`` on the body's supporting joints, zero elsewhere.
    """
    return _point_jacobians(snap.jac_world, snap.support, bodies, points)


def _point_jacobians(jw, support, bodies, points):
    p = np.asarray(points, float)
    # J_p = v0 + ω × p = [I  −[p]×] [v0; ω]: one matrix product for all points
    a = np.zeros((len(p), 3, 6))
    a[:, 0, 0] = a[:, 1, 1] = a[:, 2, 2] = 1.0
    a[:, 0, 4], a[:, 0, 5] = p[:, 2], -p[:, 1]
    a[:, 1, 3], a[:, 1, 5] = -p[:, 2], p[:, 0]
    a[:, 2, 3], a[:, 2, 4] = p[:, 1], -p[:, 0]
    jp = (a.reshape(-1, 6) @ jw).reshape(len(p), 3, jw.shape[1])
    jp *= support[np.asarray(bodies, dtype=np.intp)][:, None, :]
    return jp


def fixed_force_stiffness(snap, bodies, points, forces):
    """``Σ_p ∂(J_pᵀ f_p)/∂θ`` [N m/rad] of forces held constant in the ground frame (module docstring).

    The points are summed per joint first: with ``F̄_b = Σ f_p`` and ``P̄_b = Σ f_p p_pᵀ`` over the
    points that joint ``b`` moves, ``K_ab = (F̄_b × ω_a) · v0_b + ω_bᵀ P̄_b ω_a − tr(P̄_b) (ω_a · ω_b)``
    for every ancestor-or-self ``a`` of ``b`` (``snap.ancestor``), and ``K`` is symmetric.

    Parameters
    ----------
    snap : headneck.dynamics.Snapshot
    bodies : (k,) int
        Body index of each point.
    points, forces : (k, 3)
        Ground-frame application points [m] and forces [N].

    Returns
    -------
    (n_theta, n_theta), symmetric.
    """
    if kernels.available():
        nb, n = snap.support.shape
        k = np.empty((n, n))
        kernels.point_stiffness(snap.jac_world, snap.support, snap.ancestor, np.asarray(bodies, dtype=np.intp),
                                np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(forces, dtype=float),
                                np.empty((nb, 3)), np.empty((nb, 3, 3)), k)
        return k
    return fixed_force_stiffness_numpy(snap, bodies, points, forces)


def fixed_force_stiffness_numpy(snap, bodies, points, forces):
    """:func:`fixed_force_stiffness` in numpy (the reference the compiled kernel is tested against)."""
    s = snap.support[np.asarray(bodies, dtype=np.intp)]  # (k, n)
    f = np.asarray(forces, float)
    p = np.asarray(points, float)
    jw = snap.jac_world
    fbar = s.T @ f  # (n, 3)
    pbar = (s.T @ (f[:, :, None] * p[:, None, :]).reshape(-1, 9)).reshape(-1, 3, 3)
    v0, om = jw[:3].T, jw[3:].T  # (n, 3)
    h = cross(v0, fbar)  # v0_b × F̄_b, so that ω_a · h_b = (F̄_b × ω_a) · v0_b
    r = np.einsum("bji,bj->bi", pbar, om)  # P̄_bᵀ ω_b
    tr = pbar[:, 0, 0] + pbar[:, 1, 1] + pbar[:, 2, 2]
    k = (om @ (h + r).T - (om @ om.T) * tr[None, :]) * snap.ancestor
    return k + np.triu(k, 1).T


@dataclass
class _LineGeometry:
    pts: np.ndarray  # (n_points, 3) [m]
    jp: Optional[np.ndarray]  # (n_points, 3, n_theta)
    d: Optional[np.ndarray]  # (n_segments, 3, n_theta): J_to − J_from
    u: np.ndarray  # (n_segments, 3)
    seg_len: np.ndarray  # (n_segments,) [m]
    g: Optional[np.ndarray]  # (n_points, 3): ∂l_element/∂p
    dl: Optional[np.ndarray]  # (n_elements, n_theta) [m/rad]
    length: np.ndarray  # (n_elements,) [m]


def line_geometry(rot, org, jac_world, support, point_body, point_local, seg_from, seg_to, seg_matrix,
                  incidence=None):
    """The one numpy law of straight-segment paths (muscles, ligaments): points, lengths and ``∂l/∂θ``
    (compiled twin: :func:`headneck.dynamics.kernels.path_geometry`; the CasADi model in
    :mod:`headneck.fitting` has its own symbolic form).

    Parameters
    ----------
    rot, org : (n_bodies, 3, 3), (n_bodies, 3) [m]
        Ground-from-body rotations and body origins.
    jac_world : (6, n_theta) or None
        Pinocchio's WORLD joint Jacobian ``[v at the ground origin; ω]`` [m/rad; 1]; None: positions
        and lengths only.
    support : (n_bodies, n_theta)
        1.0 where the joint moves the body (:func:`headneck.dynamics.snapshot.body_support`).
    point_body, point_local : (n_points,) int, (n_points, 3) [m]
        Body and body-frame coordinates of each path point.
    seg_from, seg_to : (n_segments,) int
        Point indices of each segment's ends.
    seg_matrix : (n_elements, n_segments)
        1.0 where the segment belongs to the element (an element's length is the sum of its segments).
    incidence : (n_points, n_segments), optional
        +1 at each segment's end point, −1 at its start (for ``g = ∂l/∂p``).

    Returns
    -------
    _LineGeometry
        ``pts`` (n_points, 3) [m], ``u`` (n_segments, 3) unit directions, ``seg_len`` [m], ``length``
        (n_elements,) [m]; with ``jac_world`` also ``jp`` (n_points, 3, n_theta) point Jacobians
        (:func:`point_jacobians`) [m/rad], ``d = J_to − J_from``, ``dl`` (n_elements, n_theta) [m/rad]
        and ``g`` (n_points, 3) (None without ``incidence``).
    """
    pb = point_body
    pts = np.einsum("nij,nj->ni", rot[pb], point_local) + org[pb]
    dvec = pts[seg_to] - pts[seg_from]
    seg_len = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
    u = dvec / seg_len[:, None]
    geo = _LineGeometry(pts, None, None, u, seg_len, None, None, seg_matrix @ seg_len)
    if jac_world is None:
        return geo
    geo.jp = _point_jacobians(jac_world, support, pb, pts)
    geo.d = geo.jp[seg_to] - geo.jp[seg_from]
    geo.dl = seg_matrix @ np.einsum("si,sin->sn", u, geo.d)
    if incidence is not None:
        geo.g = incidence @ u
    return geo


class LinePaths:
    """Elements made of straight segments between body-fixed points (muscle paths, ligaments).

    Parameters
    ----------
    point_body : (n_points,) int
        Body index (``model.body_names``) of each point.
    point_local : (n_points, 3) [m]
        Point coordinates in their body frames.
    segment_from, segment_to : (n_segments,) int
        Point indices of each segment's ends.
    segment_element : (n_segments,) int
        Element of each segment (an element's length is the sum of its segments).
    n_elements : int
    """

    def __init__(self, point_body, point_local, segment_from, segment_to, segment_element, n_elements):
        self.point_body = np.asarray(point_body, dtype=np.intp)
        self.point_local = np.asarray(point_local, float)
        self.seg_from = np.asarray(segment_from, dtype=np.intp)
        self.seg_to = np.asarray(segment_to, dtype=np.intp)
        self.seg_element = np.asarray(segment_element, dtype=np.intp)
        npts, nseg = len(self.point_body), len(self.seg_from)
        self.n = int(n_elements)
        inc = np.zeros((npts, nseg))
        inc[self.seg_to, np.arange(nseg)] = 1.0
        inc[self.seg_from, np.arange(nseg)] = -1.0
        self._incidence = inc  # g = inc @ u
        seg_mat = np.zeros((self.n, nseg))
        seg_mat[self.seg_element, np.arange(nseg)] = 1.0
        self._seg_matrix = seg_mat
        point_element = np.full(npts, -1)
        point_element[self.seg_from] = self.seg_element
        point_element[self.seg_to] = self.seg_element
        if np.any(point_element < 0):
            raise ValueError("LinePaths: every point must end a segment")
        # the point terms weight each point by its element: a point shared by two elements would
        # need one gradient per element
        owners = np.concatenate([np.stack([self.seg_from, self.seg_element], 1),
                                 np.stack([self.seg_to, self.seg_element], 1)])
        shared = np.unique(np.unique(owners, axis=0)[:, 0], return_counts=True)
        if np.any(shared[1] > 1):
            k = int(shared[0][np.argmax(shared[1] > 1)])
            raise ValueError(f"LinePaths: point {k} belongs to more than one element; give each element its own points")
        self.point_element = point_element
        pe = np.zeros((self.n, npts))
        pe[point_element, np.arange(npts)] = 1.0
        self._point_matrix = pe
        self._compiled = kernels.available()
        self._work = None  # the compiled kernel's arrays, sized on first use

    def geometry(self, snap):
        """Positions, point Jacobians, segment directions and ``∂l/∂θ`` at the snapshot (:func:`line_geometry`)."""
        return line_geometry(snap.rot, snap.org, snap.jac_world, snap.support, self.point_body, self.point_local,
                             self.seg_from, self.seg_to, self._seg_matrix, self._incidence)

    def weighted_hessian(self, snap, geo, weights):
        """``Σ_e w_e ∂²l_e/∂θ²`` [m/rad² times the weights' unit] (module docstring)."""
        w = np.asarray(weights, float)
        c = w[self.seg_element] / geo.seg_len
        du = np.einsum("si,sin->sn", geo.u, geo.d)  # (n_seg, n_theta) uᵀ D
        n = geo.d.shape[2]
        d2 = geo.d.reshape(-1, n)
        h = (np.repeat(c, 3)[:, None] * d2).T @ d2 - (c[:, None] * du).T @ du
        fpt = w[self.point_element][:, None] * geo.g  # g_p weighted by its element
        return h + fixed_force_stiffness_numpy(snap, self.point_body, geo.pts, fpt)

    def hessian_times(self, snap, geo, theta_dot):
        """Rows ``(∂²l_e/∂θ²) θ̇`` [m/rad/s], i.e. ``∂l̇_e/∂θ``; (n_elements, n_theta).

        The point terms use the chain's prefix sums: ``(K_p θ̇)_i = g·(ω_i × V⁺_i) + g·(Ω⁻_i × J_i)``
        with ``V⁺_i = Σ_{j≥i} J_j θ̇_j`` and ``Ω⁻_i = Σ_{j<i} ω_j θ̇_j`` over the point's joints.
        """
        thd = np.asarray(theta_dot, float)
        dv = np.einsum("sin,n->si", geo.d, thd)  # relative velocity of each segment's ends
        perp = (dv - np.einsum("si,si->s", dv, geo.u)[:, None] * geo.u) / geo.seg_len[:, None]
        seg_part = self._seg_matrix @ np.einsum("si,sin->sn", perp, geo.d)
        om = snap.jac_world[3:]
        s = snap.support[self.point_body]  # (n_pts, n)
        jt = geo.jp * thd  # (n_pts, 3, n)
        vplus = np.cumsum(jt[:, :, ::-1], axis=2)[:, :, ::-1]
        wt = om[None] * (s * thd)[:, None, :]
        wminus = np.cumsum(wt, axis=2) - wt
        omb = np.broadcast_to(om[None], geo.jp.shape)
        g = geo.g[:, :, None]
        t1 = np.einsum("pin,pin->pn", g, cross(omb, vplus, axis=1))
        t2 = np.einsum("pin,pin->pn", g, cross(wminus, geo.jp, axis=1))
        return seg_part + self._point_matrix @ ((t1 + t2) * s)

    def force_partials(self, snap, tension, d_tension_d_length, d_tension_d_speed, geometry=None):
        """``∂τ/∂θ`` and ``∂τ/∂θ̇`` of ``τ = −(∂l/∂θ)ᵀ T(l, l̇)`` [N m/rad], [N m s/rad].

        Parameters
        ----------
        tension : (n_elements,) [N]
        d_tension_d_length : (n_elements,) [N/m]
        d_tension_d_speed : (n_elements,) [N s/m]; all-zero skips the ``∂l̇/∂θ`` term.
        geometry : optional
            :meth:`geometry` at ``snap`` if the caller has it already (not computed again).

        Returns
        -------
        tau_theta, tau_theta_dot (None when ``∂T/∂l̇ = 0``), dldot_dtheta (None when not needed),
        dl_dtheta (n_elements, n_theta) [m/rad]
        """
        kl = np.asarray(d_tension_d_length, float)
        kv = np.asarray(d_tension_d_speed, float)
        tension = np.ascontiguousarray(tension, dtype=float)
        rate_terms = bool(np.any(kv))
        if self._compiled and not rate_terms:
            dl, hess = self._weighted_hessian_compiled(snap, tension)
            geo = None
        else:
            geo = geometry if geometry is not None else self.geometry(snap)
            dl, hess = geo.dl, self.weighted_hessian(snap, geo, tension)
        tau_th = -hess - dl.T @ (kl[:, None] * dl)
        tau_thd = None
        hv = None
        if rate_terms:
            hv = self.hessian_times(snap, geo, snap.theta_dot)
            tau_th -= dl.T @ (kv[:, None] * hv)
            tau_thd = -dl.T @ (kv[:, None] * dl)
        return tau_th, tau_thd, hv, dl

    def _weighted_hessian_compiled(self, snap, tension):
        """``(∂l/∂θ, Σ_e T_e ∂²l_e/∂θ²)`` from :func:`headneck.dynamics.kernels.line_partials` (twin:
        :meth:`geometry` + :meth:`weighted_hessian`)."""
        nv = snap.jac_world.shape[1]
        if self._work is None or self._work[1].shape[1] != nv:
            npts, nseg, nb = len(self.point_body), len(self.seg_from), snap.support.shape[0]
            self._work = (np.empty((npts, 3)), np.empty((self.n, nv)), np.empty((3 * nseg, nv)),
                          np.empty((nseg, nv)), np.empty(nseg), np.empty((nb, 3)), np.empty((nb, 3, 3)),
                          np.empty((nv, nv)))
        pts, dl, dmat, du, seg_w, fb, pb, kmat = self._work
        kernels.line_partials(snap.rot, snap.org, snap.jac_world, snap.support, snap.ancestor, self.point_body,
                              self.point_local, self.seg_from, self.seg_to, self.seg_element, tension,
                              pts, dl, dmat, du, seg_w, fb, pb, kmat)
        hess = dmat.T @ (np.repeat(seg_w, 3)[:, None] * dmat) - du.T @ (seg_w[:, None] * du) + kmat
        return dl.copy(), hess
