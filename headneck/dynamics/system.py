"""The head-neck equations of motion, the paper's Eq. (1)-(2), as an ODE right-hand side.

    M_r(q) q̈ = Σ_k Gᵀ τ_k(t, x) − Gᵀ c(θ, θ̇),     θ = G q + θ0,

where ``c`` is Pinocchio's Coriolis/centrifugal term and the ``τ_k`` [N m, joint space] are the force
contributors: gravity, muscles (``−(∂l/∂θ)ᵀ F_T``), bushings and the impact (``J_pᵀ F``), plus any
passive tissue added later. Every contributor has the same signature,

    contributor(snapshot, own_state) -> (tau_theta [N m] (n_theta,), own_state_derivative),

and the contributions are summed in one place, :meth:`HeadNeckSystem.rhs`. The :class:`Snapshot`
holds what is computed once per evaluation (pose, body placements, frame Jacobians) so that no
contributor repeats kinematics.

For the analytic Jacobian every contributor also states its partial derivatives,
``contributor.partials(snapshot, own_state) -> headneck.dynamics.partials.Partials`` (``∂τ/∂θ``, ``∂τ/∂θ̇``,
``∂τ/∂s``, ``∂ṡ/∂θ``, ``∂ṡ/∂θ̇``, ``∂ṡ/∂s``); a contributor without ``partials`` is differenced
numerically by :meth:`HeadNeckSystem.jacobian`.

For the joint reactions (outputs only, never in the right-hand side) every contributor also states
its loads in physical form, ``contributor.loads(snapshot, own_state) -> (body_wrenches, joint_torques)``:
``body_wrenches`` (n_bodies, 6) world-frame ``[force; moment about the ground origin]`` on each body
of ``model.body_names`` [N, N m], and ``joint_torques`` (n_theta,) [N m] acting inside the joints
(e.g. intervertebral discs); either may be None. Gravity is applied by RNEA itself.

State ``x = [q, q̇, a, l_M]``: coordinates [rad], their rates [rad/s], muscle activations [-] and
fiber lengths [m] (rigid-tendon muscles have no fiber state).
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from . import kernels
from .contributor import declares_own
from .fused import FusedForces
from .field import ZERO_FIELD, FieldModel
from .snapshot import (Snapshot, body_placements_numpy, body_support, frame_placement_view, frame_placements_numpy,
                       frames_on_joints, joint_placement_view, joint_velocity_index)

__all__ = ['HeadNeckSystem']


def _add_partials(p, sl, a_th, a_thd, tau_cols, jac, G, nq):
    """One contributor's :class:`~headneck.dynamics.partials.Partials` ``p`` (its states ``sl``) into the
    Jacobian's pieces: ``∂τ/∂θ``, ``∂τ/∂θ̇`` added to ``a_th``, ``a_thd``, ``∂τ/∂s`` into ``tau_cols``' columns
    ``sl``, its state rows into ``jac`` (``∂ṡ/∂q``, ``∂ṡ/∂q̇`` through ``G``; ``∂ṡ/∂s``)."""
    if p.tau_theta is not None:
        a_th += p.tau_theta
    if p.tau_theta_dot is not None:
        a_thd += p.tau_theta_dot
    if p.tau_state is not None:
        tau_cols[:, sl] = p.tau_state
    if p.xdot_theta is not None:
        jac[sl, :nq] = p.xdot_theta @ G
    if p.xdot_theta_dot is not None:
        jac[sl, nq:2 * nq] = p.xdot_theta_dot @ G
    if p.xdot_state is not None:
        jac[sl, sl] = p.xdot_state
    if p.xdot_state_entries is not None:
        rows, cols, vals = p.xdot_state_entries
        jac[sl.start + rows, sl.start + cols] = vals


def _kinematics_and_mass(pm, data, th, from_joints):
    """Pinocchio's passes before the compiled right-hand side at the joint angles ``th`` [rad], into ``data``: the joint
    placements and WORLD joint Jacobian ``data.J`` and the mass matrix ``data.M`` [kg m²]. With ``from_joints`` (the
    compiled call forms the body placements from the joints'), ``crba`` in the WORLD convention alone: its forward pass
    writes ``data.oMi`` and ``data.J`` as ``computeJointJacobians`` does (the same numbers), its M differs from the
    LOCAL convention's by rounding (~4e-16 kg m²); else ``computeJointJacobians``, ``updateFramePlacements`` and
    ``crba``."""
    if from_joints:
        pin.crba(pm, data, th, pin.Convention.WORLD)
        return
    pin.computeJointJacobians(pm, data, th)
    pin.updateFramePlacements(pm, data)
    pin.crba(pm, data, th)


def _kinematics_and_mass_call(pm, data, th, from_joints):
    """:func:`_kinematics_and_mass` at the joint angles ``th`` [rad] (an array its caller updates in place) as one
    call without arguments: with ``from_joints`` Pinocchio's WORLD ``crba`` bound to its arguments (no Python frame
    a call), else :func:`_kinematics_and_mass` bound."""
    if from_joints:
        return partial(pin.crba, pm, data, th, pin.Convention.WORLD)
    return partial(_kinematics_and_mass, pm, data, th, False)


def _has_own_partials(contributor):
    """True when the class that defines the contributor's ``__call__`` (or one derived from it)
    defines ``partials``: a subclass that changes ``__call__`` but not ``partials`` is differenced
    numerically instead of inheriting derivatives of other physics."""
    return declares_own(contributor, "partials")


class HeadNeckSystem:
    """The ODE ``ẋ = f(t, x)`` of the head-neck model with its force contributors.

    Parameters
    ----------
    model : HeadNeckModel
    contributors : sequence
        Force contributors (see the module docstring). Those with ``n_states > 0`` own consecutive
        slices of the state after ``[q, q̇]``, in the order given.
    muscles : contributor, optional
        The muscle contributor among ``contributors`` (its activations and fiber states are the
        system's muscle states; the initial state and the reflex use it), handed over explicitly;
        None: a system without muscles (a muscle contributor among ``contributors`` is then an
        ordinary force, with no initial equilibrium).
    """

    def __init__(self, model, contributors, *, muscles=None):
        self.model = model
        self.contributors = list(contributors)
        self.nq = model.nq
        self._pm = model.pin_model
        self._data = self._pm.createData()
        #: the one workspace whose uniform field each call sets (:mod:`headneck.dynamics.field`): zero here
        #: (Coriolis/centrifugal only; gravity is a contributor), the contributors' own and the outputs' sum
        self.field_model = FieldModel(self._pm)
        self._pm0 = self.field_model.model
        self._data0 = self.field_model.create_data()
        # Pinocchio's Python crba returns the full symmetric matrix in 4.x; older versions fill only
        # the upper triangle: find out once
        m = pin.crba(self._pm0, self._data0, pin.neutral(self._pm0) + 0.1)
        self._crba_full = bool(np.array_equal(m, m.T))
        #: True when this Pinocchio's crba fills the whole mass matrix (older ones: the upper triangle)
        self.crba_full = self._crba_full
        self._G = np.ascontiguousarray(model.G)
        self._GT = np.ascontiguousarray(model.G.T)
        self._theta0 = model.theta0
        self._frames = [int(f) for f in model.body_frame_ids]
        nb = len(self._frames)
        self._rot = np.empty((nb, 3, 3))
        self._org = np.empty((nb, 3))
        self._jac = np.empty((nb, 6, self._pm.nv))
        #: Pinocchio joint that carries each body of ``model.body_names`` (for joint-space loads)
        self.body_joint = np.array([self._pm.frames[f].parentJoint for f in self._frames], dtype=int)
        # bodies on the fixed torso keep their placement: only the moving ones are read per call
        self._moving = np.array([i for i, j in enumerate(self.body_joint) if j > 0], dtype=np.intp)
        self._moving_frames = [self._frames[i] for i in self._moving]
        self._hom = np.empty((len(self._moving), 4, 4))
        #: the frame placements as one array over ``self._data`` (None: read them one by one)
        self._frame_view = frame_placement_view(self._pm, self._data)
        self._moving_frame_rows = np.array(self._moving_frames, dtype=np.intp)
        pin.framesForwardKinematics(self._pm, self._data, pin.neutral(self._pm))
        for i, fid in enumerate(self._frames):
            self._rot[i] = self._data.oMf[fid].rotation
            self._org[i] = self._data.oMf[fid].translation
        self._compiled = kernels.available()
        #: the body placements and Jacobians of :meth:`snapshot` (compiled, or its numpy twin)
        self._placements = kernels.placements() if self._compiled else body_placements_numpy
        self._frame_placements = kernels.frame_placements_kernel() if self._compiled else frame_placements_numpy
        multi = [self._pm.names[j] for j in range(1, self._pm.njoints) if self._pm.joints[j].nv != 1]
        if multi:  # supports, ancestors and the partials index joints by their one velocity
            raise ValueError(f"HeadNeckSystem needs one-DOF joints; {', '.join(multi)} have several")
        #: (n_bodies, n_theta) 1.0 where the joint moves the body of ``model.body_names``
        self.support = self._support = body_support(self._pm, self._frames)
        self._ancestor = np.zeros((self._pm.nv, self._pm.nv))
        idx_v = joint_velocity_index(self._pm)
        for j in range(1, self._pm.njoints):
            for k in self._pm.supports[j]:
                if k > 0:
                    self._ancestor[idx_v[k], idx_v[j]] = 1.0
        slices, start = [], 2 * self.nq
        for c in self.contributors:
            slices.append(slice(start, start + c.n_states))
            start += c.n_states
        self.slices = slices
        for c in self.contributors:  # contributors that evaluate a field share the system's workspace
            use = getattr(c, "use_field_model", None)
            if callable(use):
                use(self.field_model)
        self.n_states = start
        if muscles is not None and not any(c is muscles for c in self.contributors):
            raise ValueError("muscles must be one of the contributors")
        self.muscles = muscles
        # the contributors with a compiled form in one call (None: numba off or no compiled muscles)
        self._fused = FusedForces.of(self.contributors, self.slices, self._pm.nv)
        #: the model whose field ``nonLinearEffects`` and the RNEA derivatives of the compiled path apply when the
        #: fields are constant (a private copy, set once), else None (the workspace's, set at each call)
        self._field_fixed = None
        #: :meth:`rhs` without a :class:`Snapshot` object: the body placements read by the compiled call
        self._direct = False
        if self._fused is not None:
            self._fused.bind(view=self._frame_view, frames=self._moving_frame_rows, moving=self._moving,
                             rot=self._rot, org=self._org, jw=self._data.J, support=self._support, jac=self._jac,
                             ancestor=self._ancestor, G=self._G, M=self._data.M, c=self._data0.nle,
                             dtau_dq=self._data0.dtau_dq, dtau_dv=self._data0.dtau_dv, n_states=self.n_states,
                             theta0=self._theta0, joints=self._joint_placements(),
                             owners=(self._data, self._data0))
            if self._fused.constant_field is not None:
                self._field_fixed = self.field_model.fixed(self._fused.constant_field)
            self._direct = self._fused.placements and not self._fused.generic_rhs
        self.nfev = 0
        self.njev = 0
        self._snapshots = 0  # snapshot() calls: the kinematics buffers change with each
        self._last_rhs = None
        # the compiled Jacobian needs every contributor outside the compiled terms to state its partials
        self._fused_jacobian_ok = self._fused is not None and all(
            _has_own_partials(self.contributors[i]) for i in self._fused.generic_rhs)

    def _joint_placements(self):
        """``(view over data.oMi, each moving body's joint, its frame placement there)`` for the compiled call's body
        placements (:func:`headneck.dynamics._compiled_rhs.joint_frame_placements`), or None without the view."""
        omi = joint_placement_view(self._pm, self._data)
        if omi is None:
            return None
        return (omi, *frames_on_joints(self._pm, self._moving_frames))

    def slice_of(self, contributor):
        return self.slices[self.contributors.index(contributor)]

    # ------------------------------------------------------------------ kinematics once
    def snapshot(self, t, x):
        self._snapshots += 1
        nq = self.nq
        qq = x[:2 * nq].copy()  # not views of x: the solver may reuse x's buffer
        q, qd = qq[:nq], qq[nq:]
        G = self._G
        th = G @ q
        th += self._theta0
        thd = G @ qd
        pm, data = self._pm, self._data
        pin.computeJointJacobians(pm, data, th)
        pin.updateFramePlacements(pm, data)
        jw = data.J
        # the moving bodies' rot and org, then LOCAL_WORLD_ALIGNED at each body origin o: v_o = v_0 + ω × o,
        # on the body's support; the placements read in place (one array over data.oMf) or one 4 x 4 per body
        if self._frame_view is not None:
            self._frame_placements(self._frame_view, self._moving_frame_rows, self._moving, self._rot, self._org, jw,
                                   self._support, self._jac)
        else:
            hom, omf = self._hom, data.oMf
            for k, f in enumerate(self._moving_frames):
                hom[k] = omf[f].homogeneous
            self._placements(hom, self._moving, self._rot, self._org, jw, self._support, self._jac)
        return Snapshot(t, q, qd, th, thd, self._rot, self._org, self._jac, jw, self._support, self._ancestor)

    def generalized_forces(self, snap, x):
        """Σ_k τ_k [N m] (joint space) and the contributors' own state derivatives (the compiled terms in
        one call, :mod:`headneck.dynamics.fused`, when the contributors give them)."""
        if self._fused is not None:
            out = self._fused(snap, x)
            if out is not None:
                return out
        return self.generalized_forces_generic(snap, x)

    def generalized_forces_generic(self, snap, x):
        """:meth:`generalized_forces` from each contributor's own ``__call__`` (the numpy twin of the
        compiled sum, :func:`headneck.dynamics.kernels.fused_forces`)."""
        tau = np.zeros(self._pm.nv)
        xdots = []
        for c, sl in zip(self.contributors, self.slices):
            t_k, xd = c(snap, x[sl])
            tau += t_k
            if xd is not None:
                xdots.append(xd)
        return tau, xdots

    def accelerations(self, snap, tau):
        """q̈ [rad/s²] from M_r q̈ = Gᵀ (τ − c)."""
        m = pin.crba(self._pm0, self._data0, snap.theta)
        if not self._crba_full:
            m = np.triu(m) + np.triu(m, 1).T
        c = pin.nonLinearEffects(self.field_model.at(ZERO_FIELD), self._data0, snap.theta, snap.theta_dot)
        mr = self._GT @ m @ self._G
        # LAPACK's Cholesky solve directly: M_r is symmetric positive definite, and np.linalg.solve's
        # Python-side checks cost 4x the solve itself at this size
        _, qdd, info = dposv(mr, self._GT @ (tau - c))
        if info != 0:
            raise np.linalg.LinAlgError(f"the reduced mass matrix is not positive definite (LAPACK dposv info {info})")
        return qdd, mr

    def rhs(self, t, x):
        """``ẋ = f(t, x)`` (with the compiled contributors, Pinocchio's ``crba`` and ``nonLinearEffects`` and then
        one compiled call, :meth:`headneck.dynamics.fused.FusedForces.rhs`, when they are available)."""
        self.nfev += 1
        if self._direct:
            u = self._fused.excitation(t)
            if u is not None:
                return self._rhs_direct(t, x, u)
        snap, qdd, mr, xdot = self._evaluate(t, x)
        # kept for a Jacobian at the same point (the stiff solvers evaluate f, then J, at the predicted
        # state): valid while no other snapshot has overwritten the kinematics buffers
        self._last_rhs = (t, x.copy(), self._snapshots, snap, qdd, mr)
        return xdot

    def _fused_field_model(self, t):
        """The Pinocchio model with the compiled terms' uniform field at ``t`` [s] set."""
        return self._field_fixed if self._field_fixed is not None else self.field_model.at(self._fused.field(t))

    def _rhs_direct(self, t, x, u):
        """:meth:`rhs` of a system whose contributors are all compiled terms: the kinematics that
        :meth:`snapshot` computes, without its object (the compiled call reads the body placements from Pinocchio's
        Data); the record for the Jacobian holds the state and ``θ``, its :class:`Snapshot` is made on reuse."""
        self._snapshots += 1  # the kinematics buffers change
        if not (x.flags.c_contiguous and x.dtype == np.float64):
            x = np.ascontiguousarray(x, dtype=float)
        nq, G, fused = self.nq, self._G, self._fused
        th = G.dot(x[:nq])  # ndarray.dot: the product of G @ q (the same BLAS call), with less overhead
        th += self._theta0
        thd = G.dot(x[nq:2 * nq], out=fused.thd)
        pm, data = self._pm, self._data
        _kinematics_and_mass(pm, data, th, fused.from_joints)
        pin.nonLinearEffects(self._fused_field_model(t), self._data0, th, thd)
        xdot, _ = fused.rhs(None, x, u, t)
        # the state as bytes: compared by the Jacobian in 0.2 us (np.array_equal: 1.5 us, ~9 in situ)
        self._last_rhs = (t, x.tobytes(), self._snapshots, None, None, None, th)
        return xdot.copy()

    def kept_rhs(self, keep, x0):
        """``rhs_k(t, xr) -> ẋ[keep]`` [state units/s]: :meth:`rhs` at the full state whose rows ``keep`` (ascending
        state indices) are ``xr`` and the others those of ``x0`` (the constant states of
        :mod:`headneck.dynamics.reduction`), as :meth:`_rhs_direct` computes it but with the state's embedding, the
        joint angles and the kept rows of ``ẋ`` formed in the compiled calls (fewer Python operations a call; the
        same numbers, see :func:`headneck.dynamics._compiled_rhs.state_kernel`); a new array each call. None when
        :meth:`rhs` is not all compiled terms (the caller embeds and cuts)."""
        if not self._direct:
            return None
        keep = np.asarray(keep, dtype=np.intp)
        base = np.array(x0, dtype=float)  # the constant states
        fused = self._fused
        xr_buf, state, run, x_full, th, xr_dot, token, claim = fused.kept_rhs(keep, x0)
        # the calls bound once: the muscles' input (fused.excitation's), Pinocchio's passes on the plan's joint angles
        # and rates (arrays updated in place by state()), the point forces' magnitudes (None: none) and the terms' done
        excitation, points, after = fused.m_term.inputs, fused.point_forces_call(), fused.after_call()
        mass = _kinematics_and_mass_call(self._pm, self._data, th, fused.from_joints)
        nle, field, data0, thd = pin.nonLinearEffects, self._fused_field_model, self._data0, fused.thd
        fixed = None if self._field_fixed is None else partial(nle, self._field_fixed, data0, th, thd)
        k = keep.size
        xr_in, xr_dot_k = xr_buf[:k], xr_dot[:k]

        def rhs_k(t, xr):
            u = excitation(t)
            if u is None:  # the compiled right-hand side declines this call: rhs at the embedded state
                x = base.copy()
                x[keep] = xr
                return np.asarray(self.rhs(t, x))[keep]
            self.nfev += 1
            self._snapshots += 1  # the kinematics buffers change
            if fused.kept_owner is not token:  # another reduced run of this system set the plan's rows since
                claim()
            xr_in[:] = xr
            state()
            mass()
            if fixed is not None:
                fixed()
            else:
                nle(field(t), data0, th, thd)
            if points is not None:
                points(t)
            ok, lowest = run(u)
            after(t, ok, lowest)
            # the record for the Jacobian at this point (:meth:`_rhs_direct`'s; th is valid while no later call
            # changes the kinematics, which the record's count checks)
            self._last_rhs = (t, x_full.tobytes(), self._snapshots, None, None, None, th)
            return xr_dot_k.copy()

        return rhs_k

    def _reusable(self, t, x):
        """The record of the last :meth:`rhs` when it was at ``(t, x)`` and no snapshot has overwritten its
        kinematics since, else None (a record of :meth:`_rhs_direct` holds the float64 state's bytes)."""
        last = self._last_rhs
        if last is None or last[0] != t or last[2] != self._snapshots:
            return None
        xr = last[1]
        if isinstance(xr, bytes):
            same = xr == np.ascontiguousarray(x, dtype=float).tobytes()
        else:
            same = np.array_equal(xr, x)
        return last if same else None

    def _evaluate(self, t, x):
        """Snapshot, q̈, M_r and ẋ at ``(t, x)`` (copies, not the fused buffers)."""
        snap = self.snapshot(t, x)
        fused = self._fused
        u = fused.excitation(t) if fused is not None else None
        if u is None:
            tau, xdots = self.generalized_forces_generic(snap, x)
            qdd, mr = self.accelerations(snap, tau)
            return snap, qdd, mr, np.concatenate([snap.qdot, qdd, *xdots])
        th = snap.theta
        # into the Data the compiled call reads (its upper triangle), in the convention of :meth:`_rhs_direct` (the
        # same M as there: a Jacobian reusing that call's record equals one computed afresh)
        if fused.from_joints:
            pin.crba(self._pm, self._data, th, pin.Convention.WORLD)
        else:
            pin.crba(self._pm, self._data, th)
        pin.nonLinearEffects(self._fused_field_model(t), self._data0, th, snap.theta_dot)
        xdot, mr = fused.rhs(snap, x, u)
        nq = self.nq
        return snap, xdot[nq:2 * nq].copy(), mr.copy(), xdot.copy()

    def rhs_generic(self, t, x):
        """:meth:`rhs` from each contributor's own ``__call__`` and the numpy reduced solve (the numpy twin of
        :func:`headneck.dynamics._compiled_rhs.rhs_kernel`)."""
        snap = self.snapshot(t, x)
        tau, xdots = self.generalized_forces_generic(snap, x)
        qdd, _ = self.accelerations(snap, tau)
        return np.concatenate([snap.qdot, qdd, *xdots])

    def _base_evaluation(self, t, x):
        """Snapshot, q̈ and M_r at ``(t, x)``: those of the last :meth:`rhs` call if it was at the same
        point and its kinematics are still current, else computed."""
        last = self._reusable(t, x)
        if last is not None:
            if last[3] is not None:
                return last[3], last[4], last[5]
            # a record of :meth:`_rhs_direct`: its kinematics are in the buffers, q̈ and M_r in the fused ones
            nq, xr, fused = self.nq, np.frombuffer(last[1]).copy(), self._fused
            snap = Snapshot(t, xr[:nq], xr[nq:2 * nq], last[6], fused.thd.copy(), self._rot, self._org, self._jac,
                            self._data.J, self._support, self._ancestor)
            return snap, fused.xdot[nq:2 * nq].copy(), fused.mr.copy()
        snap, qdd, mr, _ = self._evaluate(t, x)
        return snap, qdd, mr

    def jacobian(self, t, x):
        """∂f/∂x, analytic.

        With ``θ = G q + θ0`` and the reduced equations ``G ᵀ(ID(θ, θ̇, G q̈) − Σ τ_k) = 0``
        (``ID = M θ̈ + c``, gravity being a contributor), the implicit function theorem gives

            ∂q̈/∂q = M_r⁻¹ Gᵀ (Σ ∂τ_k/∂θ − ∂ID/∂θ) G,   ∂q̈/∂q̇ = M_r⁻¹ Gᵀ (Σ ∂τ_k/∂θ̇ − ∂ID/∂θ̇) G,
            ∂q̈/∂s = M_r⁻¹ Gᵀ ∂τ/∂s,

        with ``∂ID`` from Pinocchio's ``computeRNEADerivatives`` at the current ``θ̈`` (the
        derivative of forward dynamics that ``computeABADerivatives`` gives, reduced through ``G``)
        and each contributor's :meth:`partials`. A contributor without ``partials`` of its own (see
        :func:`_has_own_partials`) is differenced numerically in ``q`` and ``q̇`` (and its own states).

        Right after :meth:`rhs` at the same ``(t, x)`` the kinematics, ``q̈`` and ``M_r`` of that call
        are reused; this assumes the contributors' parameters (e.g. the excitation) did not change
        in between.

        Returns
        -------
        ndarray (n_states, n_states)
            ``∂ẋ/∂x`` in the units of the state and its rate (rows ``ẋ``, columns ``x``).
        """
        self.njev += 1
        fused = self._fused
        if fused is not None and fused.jacobian_ready and self._fused_jacobian_ok:
            u = fused.excitation(t)
            if u is not None:
                return self._jacobian_fused(t, x, u)
        return self.jacobian_generic(t, x)

    def _jacobian_fused(self, t, x, u):
        """:meth:`jacobian` with the compiled terms' partials and the reduced solve in one compiled call
        (:meth:`headneck.dynamics.fused.FusedForces.jacobian`); the other contributors' partials as in
        :meth:`jacobian_generic`, gravity's (the uniform fields') in Pinocchio's RNEA derivatives."""
        n, fused = self.n_states, self._fused
        if self._direct:
            return self._jacobian_direct(t, x, u, None, n)
        nq = self.nq
        jac = np.zeros((n, n))
        snap, qdd, mr = self._base_evaluation(t, x)
        did_dth, did_dthd, _ = pin.computeRNEADerivatives(self._fused_field_model(t), self._data0,
                                                          snap.theta, snap.theta_dot, self._G @ qdd)
        a_th, a_thd, tau_cols = fused.a_th, fused.a_thd, fused.tau_cols
        np.negative(did_dth, out=a_th)
        np.negative(did_dthd, out=a_thd)
        tau_cols.fill(0.0)
        for i in fused.generic_rhs:
            sl = self.slices[i]
            _add_partials(self.contributors[i].partials(snap, x[sl]), sl, a_th, a_thd, tau_cols, jac, self._G, nq)
        return fused.jacobian(t, x, snap.theta_dot, u, mr, jac, True)

    def _jacobian_direct(self, t, x, u, pos, k):
        """:meth:`_jacobian_fused` of a system whose contributors are all compiled terms (:meth:`_rhs_direct`): the
        RNEA derivatives read from the Data by the compiled call, the muscles' paths of the right-hand side at this
        point reused; rows and columns ``pos`` of the full Jacobian (None: all) into a new (k, k) array."""
        fused = self._fused
        last = self._reusable(t, x)
        if last is None or last[3] is not None:
            self._rhs_direct(t, x, u)  # the kinematics, q̈, M_r and the paths of this point into the buffers
            last = self._last_rhs
        nq = self.nq
        pin.computeRNEADerivatives(self._fused_field_model(t), self._data0, last[6], fused.thd,
                                   self._G.dot(fused.xdot[nq:2 * nq]))
        # zeroed by the compiled call itself (with the rest it writes; np.zeros' memset costs as much again); the
        # point forces in the plan are this point's (the right-hand side at (t, x) just set them)
        return fused.jacobian(t, x, fused.thd, u, fused.mr, np.empty((k, k)), False, True, pos, points=False)

    def kept_jacobian(self, keep):
        """``jac(t, x) -> ∂ẋ/∂x`` restricted to the rows and columns ``keep`` (ascending state indices), ``x`` the
        full state: :meth:`jacobian`'s sub-matrix, formed without the other columns when the compiled call makes the
        whole Jacobian (:mod:`headneck.dynamics.reduction`'s constant states), else cut out of :meth:`jacobian`."""
        keep = np.asarray(keep, dtype=np.intp)
        pos = np.full(self.n_states, -1, dtype=np.intp)
        pos[keep] = np.arange(keep.size)
        fused, k, index = self._fused, keep.size, np.ix_(keep, keep)
        direct = self._direct and fused.jacobian_ready
        excitation = fused.m_term.inputs if direct else None  # fused.excitation's call

        def jac(t, x):
            if direct:
                u = excitation(t)
                if u is not None:
                    self.njev += 1
                    return self._jacobian_direct(t, x, u, pos, k)
            return self.jacobian(t, x)[index]

        return jac

    def jacobian_generic(self, t, x):
        """:meth:`jacobian` from each contributor's own ``partials`` and NumPy's solve (the numpy twin of
        :func:`headneck.dynamics._compiled_jacobian.jacobian_kernel`)."""
        nq, n = self.nq, self.n_states
        G = self._G
        snap, qdd, mr = self._base_evaluation(t, x)
        did_dth, did_dthd, _ = pin.computeRNEADerivatives(self.field_model.at(ZERO_FIELD), self._data0, snap.theta,
                                                          snap.theta_dot, G @ qdd)
        a_th = -did_dth
        a_thd = -did_dthd
        # rows: [q̈ (through M_r⁻¹ Gᵀ), own-state rates]; columns: [q, q̇, own states]
        tau_cols = np.zeros((self._pm.nv, n))  # ∂τ/∂x in joint space (q, q̇ columns added below)
        jac = np.zeros((n, n))
        jac[:nq, nq:2 * nq] = np.eye(nq)
        numeric = []
        for c, sl in zip(self.contributors, self.slices):
            if not _has_own_partials(c):
                numeric.append((c, sl))
                continue
            _add_partials(c.partials(snap, x[sl]), sl, a_th, a_thd, tau_cols, jac, G, nq)
        tau_cols[:, :nq] = a_th @ G
        tau_cols[:, nq:2 * nq] = a_thd @ G
        if numeric:
            self._numeric_partials(t, x, numeric, tau_cols, jac)
        jac[nq:2 * nq] = np.linalg.solve(mr, self._GT @ tau_cols)
        return jac

    def _numeric_partials(self, t, x, contributors, tau_cols, jac):
        """Forward differences of contributors without ``partials`` (added into ``tau_cols``, ``jac``)."""
        nq, nv = self.nq, self._pm.nv

        def evaluate(xx):
            snap = self.snapshot(t, xx)
            out = []
            for c, sl in contributors:
                tau_k, xd = c(snap, xx[sl])
                # copies: a contributor may return its own buffers, overwritten by the next call
                out.append((np.broadcast_to(np.asarray(tau_k, float), (nv,)).copy(), None if xd is None else np.array(xd)))
            return out

        base = evaluate(x)
        cols = list(range(2 * nq)) + [j for _, sl in contributors for j in range(sl.start, sl.stop)]
        for j in cols:
            h = 1.4901161193847656e-08 * max(1.0, abs(x[j]))
            xp = x.copy()
            xp[j] += h
            for (c, sl), (t0, xd0), (t1, xd1) in zip(contributors, base, evaluate(xp)):
                tau_cols[:, j] += (t1 - t0) / h
                if xd0 is not None:
                    jac[sl, j] = (xd1 - xd0) / h
