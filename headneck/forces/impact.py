"""The impact force on the skull as a force contributor (point force [N], its generalized force
[N m]).

The impact's direction is a ground direction. With a turning torso (``[torso] rotation_table``,
:class:`~headneck.forces.torso_rotation.BaseRotation`) the model is integrated in the T1 frame, which turns by
θ(t) about ground z; the force the model feels is then ``R(θ(t))ᵀ F(t)`` (T1 frame), and that turned
force is what :meth:`ImpactLoad.__call__`, its partials, loads and compiled ``"point_force"`` term
apply. It depends on t only, so the partials keep the form of a force fixed in the model's frame. The
``/impact/force`` dataset stays the ground-frame force ``F(t)``.
"""

from __future__ import annotations


import numpy as np

from ..dynamics.contributor import BlockLoads, read_only, reused_block_array
from ..dynamics.fused import CompiledTerm
from ..dynamics.partials import Partials, cross, fixed_force_stiffness
from ..dynamics.snapshot import point_wrenches

__all__ = ['ImpactLoad']

#: frame of the ``/impact/force`` dataset
IMPACT_FRAME = "ground (inertial)"


class ImpactLoad:
    """The impact: force ``F(t)`` [N] (ground direction) at a point fixed on the skull, ``τ = J_pᵀ F``.

    Parameters
    ----------
    model : HeadNeckModel
    impact : headneck.forces.pulses.Impact
    rotation : headneck.forces.torso_rotation.TorsoRotation, optional
        The torso's rotation θ(t) when the model's base (T1) turns (the case's ``[torso]
        rotation_table``): the force is applied as ``R(θ(t))ᵀ F(t)`` [N] in the turning T1 frame the
        model is integrated in (:meth:`force`). None: the base does not turn, ``F(t)`` as given.
    """

    n_states = 0

    def __init__(self, model, impact, rotation=None):
        self.impact = impact
        self.rotation = rotation
        self.point = np.asarray(impact.point, float)
        self.skull = model.body_names.index("skull")
        self._unit = np.asarray(impact.direction, float)  # unit on construction of the Impact
        self._wrench = np.empty(6)

    def force(self, t):
        """The force [N] the model feels, in its base frame: (3,) for a scalar ``t`` [s], (n, 3) for a 1-D
        ``t``; the ground force ``F(t)`` turned into the T1 frame by ``R(θ(t))ᵀ`` with a rotation."""
        f = np.asarray(self.impact.force(t), float)
        return f if self.rotation is None else self.rotation.to_base(t, f)

    def _force_at(self, t):
        """:meth:`force` at a scalar ``t`` [s], (3,), without the vectorized pulse's overhead."""
        f = self.impact.pulse(t) * self._unit
        return f if self.rotation is None else self.rotation.to_base(t, f)

    def __call__(self, snap, state):
        mag = self.impact.pulse(snap.t)
        if mag == 0.0:
            return 0.0, None
        f = mag * self._unit
        if self.rotation is not None:  # the ground force in the turning T1 frame
            f = self.rotation.to_base(snap.t, f)
        w = self._wrench  # [F; r × F] at the skull frame origin
        w[:3] = f
        # Python floats: the same IEEE products as numpy scalars, without their per-operation overhead
        (r0, r1, r2), (f0, f1, f2) = (snap.rot[self.skull] @ self.point).tolist(), f.tolist()
        w[3:] = (r1 * f2 - r2 * f1, r2 * f0 - r0 * f2, r0 * f1 - r1 * f0)
        return w @ snap.jac[self.skull], None

    def compiled_term(self):
        """The ``"point_force"`` form of :meth:`__call__` (:mod:`headneck.dynamics.fused`): the skull point and
        the force [N] at ``t`` in the model's base frame (turned by the rotation, as :meth:`force`)."""
        return CompiledTerm("point_force", (self.skull, self.point), inputs=self._force_at,
                            along=(self.impact.pulse, self._unit) if self.rotation is None else None)

    def partials(self, snap, state):
        """``∂(J_pᵀ F)/∂θ`` with ``F`` fixed in the model's base frame (it depends on t only, turned or
        not; :func:`headneck.dynamics.partials.fixed_force_stiffness`)."""
        f = self._force_at(snap.t)  # as __call__
        if not np.any(f):
            return Partials()
        i = self.skull
        p = snap.rot[i] @ self.point + snap.org[i]
        return Partials(tau_theta=fixed_force_stiffness(snap, [i], p[None, :], f[None, :]))

    @property
    def breakpoints(self):
        """Times [s] where the pulse is not smooth."""
        return self.impact.breakpoints

    def block_loads(self, block, own_states):
        """:meth:`loads` on a block of samples, with the dataset ``/impact/force`` [N] (ground frame, not
        turned: the force as the case gives it); the body wrenches [N; N m] in an array reused from block to
        block (:func:`~headneck.dynamics.contributor.reused_block_array`)."""
        i = self.skull
        n = len(block.t)
        ground = np.asarray(self.impact.force(block.t), float).reshape(n, 3)
        f = ground if self.rotation is None else self.rotation.to_base(block.t, ground)
        p = np.einsum("cij,j->ci", block.rot[:, i], self.point) + block.org[:, i]  # the skull point
        # only the skull's rows are ever written: the others stay the zeros of the new array
        w = reused_block_array(self, "body_wrenches", (n, block.rot.shape[1], 6), zero=True)
        w[:, i, :3] = f
        cross(p, f, out=w[:, i, 3:])  # p × f into the moment rows
        attrs = {"frame": IMPACT_FRAME}
        if self.rotation is not None:
            attrs["torso_rotation"] = "applied in the turning T1 frame as R(theta)^T F; stored in ground"
        return BlockLoads(None, read_only(w), {"/impact/force": (ground, "N", attrs)})

    def loads(self, snap, state):
        """The impact force at its skull point (base frame, as :meth:`force`)."""
        i = self.skull
        p = snap.rot[i] @ self.point + snap.org[i]
        return point_wrenches(len(snap.rot), [i], p[None, :], self._force_at(snap.t)[None, :]), None
