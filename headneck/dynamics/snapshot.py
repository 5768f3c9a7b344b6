"""Kinematics computed once per evaluation: the :class:`Snapshot` (one state) and the
:class:`BlockKinematics` (a block of output samples), the numpy body Jacobians and point wrenches on
bodies.

Units: SI (m, rad, N, N m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .partials import cross

__all__ = ['Snapshot', 'BlockKinematics', 'point_wrenches', 'body_jacobians_numpy', 'body_placements_numpy',
           'frame_placements_numpy', 'frame_placement_view', 'joint_placement_view', 'frames_on_joints',
           'body_support']


@dataclass
class Snapshot:
    """Kinematics at one state, shared by every force contributor (all ground frame, SI).

    Attributes
    ----------
    t : float [s]
    q, qdot : (n_q,) [rad], [rad/s]
    theta, theta_dot : (n_theta,) joint angles [rad] and rates [rad/s]
    rot : (n_bodies, 3, 3) ground-from-body rotations of ``model.body_names``
    org : (n_bodies, 3) body-frame origins [m]
    jac : (n_bodies, 6, n_theta) world-aligned frame Jacobians ``[v; ω]`` of each body-frame origin
        per joint rate
    jac_world : (6, n_theta) Pinocchio's WORLD joint Jacobian: column i is joint i's unit motion
        ``[v at the ground origin; ω]``; a point p of body b moves with
        ``(jac_world[:3] − p × jac_world[3:]) · support[b]``
    support : (n_bodies, n_theta) 1.0 where the joint moves the body, else 0.0
    ancestor : (n_theta, n_theta) 1.0 where joint i is joint j's ancestor or joint j itself
    """

    t: float
    q: np.ndarray
    qdot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    rot: np.ndarray
    org: np.ndarray
    jac: np.ndarray
    jac_world: np.ndarray
    support: np.ndarray
    ancestor: np.ndarray = None


def body_support(pin_model, frame_ids):
    """(n_bodies, n_theta) 1.0 where the joint moves the body of each frame in ``frame_ids`` (the
    joints supporting its parent joint), else 0.0; for one-DOF joints."""
    support = np.zeros((len(frame_ids), pin_model.nv))
    for i, f in enumerate(frame_ids):
        for k in pin_model.supports[int(pin_model.frames[int(f)].parentJoint)]:
            if k > 0:
                support[i, pin_model.joints[k].idx_v] = 1.0
    return support


def body_jacobians_numpy(jw, org, support, out=None):
    """LOCAL_WORLD_ALIGNED body Jacobians from Pinocchio's WORLD joint Jacobian (numpy twin of
    :func:`headneck.dynamics.kernels.body_jacobians`; leading axes, e.g. samples, broadcast).

    Parameters
    ----------
    jw : (..., 6, n_theta)
        WORLD joint Jacobian ``[v at the ground origin; ω]`` [m/rad; 1].
    org : (..., n_bodies, 3)
        Body origins [m], ground frame.
    support : (n_bodies, n_theta)
        1.0 where the joint moves the body.
    out : (..., n_bodies, 6, n_theta), optional
        Output array.

    Returns
    -------
    ndarray (..., n_bodies, 6, n_theta)
        ``[v_o; ω]`` per body origin ``o``: ``v_o = v_0 + ω × o`` [m/rad; 1], on the body's support.
    """
    jw, org = np.asarray(jw, float), np.asarray(org, float)
    if out is None:
        out = np.empty(org.shape[:-1] + jw.shape[-2:])
    lin, ang = jw[..., None, :3, :], jw[..., None, 3:, :]  # (..., 1, 3, n_theta)
    o = org[..., :, :, None]  # (..., n_bodies, 3, 1)
    wx, wy, wz = ang[..., 0, :], ang[..., 1, :], ang[..., 2, :]
    ox, oy, oz = o[..., 0, :], o[..., 1, :], o[..., 2, :]
    out[..., 3:, :] = ang
    out[..., 0, :] = lin[..., 0, :] + wy * oz - wz * oy
    out[..., 1, :] = lin[..., 1, :] + wz * ox - wx * oz
    out[..., 2, :] = lin[..., 2, :] + wx * oy - wy * ox
    out *= np.asarray(support)[:, None, :]
    return out


def body_placements_numpy(hom, moving, rot, org, jw, support, jac):
    """Rotations and origins of the bodies ``moving`` from their 4 × 4 placements ``hom`` (k, 4, 4) into ``rot``
    (nb, 3, 3), ``org`` (nb, 3) [m], then :func:`body_jacobians_numpy` into ``jac`` (numpy twin of
    :func:`headneck.dynamics.kernels.body_placements`)."""
    rot[moving] = hom[:, :3, :3]
    org[moving] = hom[:, :3, 3]
    body_jacobians_numpy(jw, org, support, jac)


def frame_placements_numpy(view, frames, moving, rot, org, jw, support, jac):
    """Numpy twin of :func:`headneck.dynamics.kernels.frame_placements`: rotations and origins of the bodies
    ``moving`` from the rows ``frames`` of ``view`` (n_frames, 12; rotation column-major, then translation)
    into ``rot``, ``org`` [m], then :func:`body_jacobians_numpy` into ``jac``."""
    v = view[frames]
    rot[moving] = v[:, :9].reshape(-1, 3, 3).transpose(0, 2, 1)
    org[moving] = v[:, 9:]
    body_jacobians_numpy(jw, org, support, jac)


def frame_placement_view(pin_model, data):
    """A read-only (n_frames, 12) array over ``data.oMf`` itself [-, m]: per frame its rotation column-major,
    then its translation, updated in place by every Pinocchio call that writes the frame placements; or None
    when this Pinocchio does not store them as one array of 3 x 3 + 3 doubles (then read them one by one).

    The view aliases ``data``'s memory (Pinocchio's rotation and translation accessors return such views): it is
    valid while ``data`` lives, and is checked here against the accessors at two configurations."""
    import pinocchio as pin

    return _placement_view(pin_model, data, lambda: data.oMf, pin.framesForwardKinematics)


def joint_placement_view(pin_model, data):
    """As :func:`frame_placement_view` over ``data.oMi``, the joints' placements [-, m] (n_joints, 12), written by
    every Pinocchio call that runs the forward kinematics (``computeJointJacobians``, ``crba`` in the WORLD
    convention, ...); or None."""
    import pinocchio as pin

    return _placement_view(pin_model, data, lambda: data.oMi, pin.forwardKinematics)


def _placement_view(pin_model, data, placements, update):
    """The (n, 12) view of :func:`frame_placement_view` over the SE3 vector ``placements()`` of ``data``, checked after
    ``update(pin_model, data, q)`` at two random configurations; or None."""
    import pinocchio as pin

    omf = placements()
    n = len(omf)
    if n < 2:
        return None
    addr = lambda a: a.__array_interface__["data"][0]  # noqa: E731
    r0, t0 = omf[0].rotation, omf[0].translation
    stride = addr(omf[1].rotation) - addr(r0)
    if (r0.strides != (8, 24) or t0.strides != (8,) or addr(t0) - addr(r0) != 72 or stride < 96
            or any(addr(omf[k].rotation) - addr(r0) != k * stride for k in range(n))):
        return None
    view = np.lib.stride_tricks.as_strided(r0, shape=(n, 12), strides=(stride, 8), writeable=False)
    for _ in range(2):
        update(pin_model, data, pin.randomConfiguration(pin_model, -np.ones(pin_model.nq), np.ones(pin_model.nq)))
        omf = placements()
        for k in range(n):
            if not (np.array_equal(view[k, :9].reshape(3, 3).T, omf[k].rotation)
                    and np.array_equal(view[k, 9:], omf[k].translation)):
                return None
    return view


def frames_on_joints(pin_model, frame_ids):
    """Each frame's parent joint (k,) and its placement in that joint's frame (k, 12) [-, m] (rotation
    column-major, then translation: the rows of :func:`joint_placement_view`), for
    :func:`headneck.dynamics._compiled_rhs.joint_frame_placements`."""
    joints = np.array([pin_model.frames[int(f)].parentJoint for f in frame_ids], dtype=np.intp)
    local = np.array([np.concatenate([pin_model.frames[int(f)].placement.rotation.T.ravel(),
                                      pin_model.frames[int(f)].placement.translation]) for f in frame_ids]).reshape(-1, 12)
    return joints, np.ascontiguousarray(local, dtype=float)


def point_wrenches(n_bodies, bodies, points, forces):
    """World wrenches per body [N; N m about the ground origin] of point forces.

    Parameters
    ----------
    n_bodies : int
    bodies : (k,) int
        Body index of each force.
    points, forces : (k, 3)
        Application points [m] and forces [N], ground frame.
    """
    bodies = np.asarray(bodies, dtype=np.intp)
    forces = np.asarray(forces, float)
    torque = cross(np.asarray(points, float), forces)
    w = np.empty((n_bodies, 6))
    for k in range(3):  # bincount sums per body (np.add.at is ~10x slower at these sizes)
        w[:, k] = np.bincount(bodies, weights=forces[:, k], minlength=n_bodies)
        w[:, 3 + k] = np.bincount(bodies, weights=torque[:, k], minlength=n_bodies)
    return w


class BlockKinematics:
    """The kinematics of a block of C output samples, for the contributors' ``block_loads``.

    Attributes
    ----------
    t : (C,) [s]; x : (C, n_states) the states
    q, qd : (C, n_q) [rad, rad/s]; th, thd : (C, n_theta) joint angles and rates [rad, rad/s]
    rot : (C, n_bodies, 3, 3), org : (C, n_bodies, 3) [m] body placements, ground frame
    twist : (C, n_bodies, 6) ``[v of the point at the ground origin; ω]`` of each body [m/s, rad/s]
    jw : (C, 6, n_theta) Pinocchio's WORLD joint Jacobians
    support : (n_bodies, n_theta) 1.0 where the joint moves the body
    jac : (C, n_bodies, 6, n_theta) the body Jacobians of :class:`Snapshot` (computed on first use)
    rot_c, org_c, twist_c : the same arrays component-major, (3, 3, n_bodies, C), (3, n_bodies, C),
        (6, n_bodies, C) (computed on first use)

    The lazily computed arrays are caches of this block only (a new block is a new object).
    """

    def __init__(self, support, *, t, x, q, qd, th, thd, rot, org, jw, twist):
        self.support = support
        self.t, self.x, self.q, self.qd, self.th, self.thd = t, x, q, qd, th, thd
        self.rot, self.org, self.jw, self.twist = rot, org, jw, twist
        self._cache = {}

    def _cached(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def rot_c(self):
        return self._cached("rot_c", lambda: np.ascontiguousarray(self.rot.transpose(2, 3, 1, 0)))

    @property
    def org_c(self):
        return self._cached("org_c", lambda: np.ascontiguousarray(self.org.transpose(2, 1, 0)))

    @property
    def twist_c(self):
        return self._cached("twist_c", lambda: np.ascontiguousarray(self.twist.transpose(2, 1, 0)))

    @property
    def jac(self):
        return self._cached("jac", lambda: body_jacobians_numpy(self.jw, self.org, self.support))

    @classmethod
    def of_snapshot(cls, snap, x):
        """The one-sample block of a :class:`Snapshot` and its state ``x`` (n_states,)."""
        twist = (snap.jac_world @ (snap.support.T * snap.theta_dot[:, None])).T  # (n_bodies, 6)
        return cls(snap.support, t=np.array([snap.t]), x=np.asarray(x)[None], q=snap.q[None], qd=snap.qdot[None],
                   th=snap.theta[None], thd=snap.theta_dot[None], rot=snap.rot[None], org=snap.org[None],
                   jw=snap.jac_world[None], twist=twist[None])

    def snapshot(self, c):
        """The :class:`Snapshot` of sample ``c``."""
        return Snapshot(float(self.t[c]), self.q[c], self.qd[c], self.th[c], self.thd[c], self.rot[c],
                        self.org[c], self.jac[c], self.jw[c], self.support)
