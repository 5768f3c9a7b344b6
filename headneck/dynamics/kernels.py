"""Compiled (numba) inner loops of the right-hand side: body Jacobians, muscle path geometry,
bushings, and the muscles' whole contribution in one call. Each kernel has a twin (numpy in
:mod:`headneck.dynamics`, or the separate kernels for the fused muscle call) that computes the same
quantities; the twin is used when numba is missing or ``HEADNECK_NO_NUMBA`` is set, and the tests
check both agree. The compiled functions live in :mod:`headneck.dynamics._compiled`, imported on first use.

Compiled code is cached on disk (``cache=True``), so only the first process after a change pays
the compilation.
"""

from __future__ import annotations

import numpy as np

from ..compiled import enabled

__all__ = ["available", "path_geometry", "body_jacobians", "body_placements", "frame_placements", "bushing_torques", "muscle_forces",
           "bushing_partials", "line_partials", "point_stiffness", "muscle_block", "fused_forces", "fused_rhs",
           "fused_jacobian", "fused_kept_rhs"]


def available():
    """True when the compiled kernels are on (:func:`headneck.compiled.enabled`)."""
    return enabled()


_k = None  # the compiled module, imported on first use


def _kernels():
    """The compiled module :mod:`headneck.dynamics._compiled`, imported (and its kernels compiled) on first use."""
    global _k
    if _k is None:
        from . import _compiled

        _k = _compiled
    return _k


def body_jacobians(jw, org, support, jac):
    """LOCAL_WORLD_ALIGNED body Jacobians ``[J_v + ω × o; J_ω] ⊙ support`` into ``jac`` (nb, 6, nv)."""
    _kernels().jac_kernel(jw, org, support, jac)


def body_placements(hom, moving, rot, org, jw, support, jac):
    """Rotations and origins of the bodies ``moving`` from their placements ``hom`` (k, 4, 4) into ``rot``
    (nb, 3, 3), ``org`` (nb, 3) [m], then :func:`body_jacobians` into ``jac``, in one call."""
    _kernels().placements_kernel(hom, moving, rot, org, jw, support, jac)


def placements():
    """The compiled :func:`body_placements` itself (the snapshot's per-call form, without this module's call)."""
    return _kernels().placements_kernel


def frame_placements(view, frames, moving, rot, org, jw, support, jac):
    """As :func:`body_placements`, reading the placements from ``view`` (n_frames, 12), each frame's rotation
    column-major then its translation (:func:`headneck.dynamics.snapshot.frame_placement_view`), at the rows
    ``frames`` of the bodies ``moving``."""
    _kernels().frame_placements_kernel(view, frames, moving, rot, org, jw, support, jac)


def frame_placements_kernel():
    """The compiled :func:`frame_placements` itself (the snapshot's per-call form)."""
    return _kernels().frame_placements_kernel


def bushing_torques(rot, jac, b1, b2, k, d, theta_dot, tau, cos_b):
    """Joint-space torques [N m] of OpenSim bushings (see :class:`headneck.forces.bushings.Bushings`) into
    ``tau``, and the cosine of each bushing's middle (Y) Euler angle into ``cos_b``."""
    _kernels().bushing_kernel(rot, jac, b1, b2, k, d, theta_dot, tau, cos_b)


def path_geometry(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                  length, dl, speed):
    """Muscle path lengths [m], ∂l/∂θ [m/rad] and speeds [m/s] into the given output arrays.

    Parameters
    ----------
    rot, org, jac : (nb, 3, 3), (nb, 3), (nb, 6, nv)
        Body rotations, origins [m] and LOCAL_WORLD_ALIGNED Jacobians of the snapshot.
    point_body, point_local : (np,) int, (np, 3) [m]
    seg_from, seg_to, seg_muscle : (ns,) int
    theta_dot : (nv,) [rad/s]
    length, dl, speed : (nm,), (nm, nv), (nm,)
        Outputs, overwritten.
    """
    _kernels().path_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                 length, dl, speed)


def muscle_forces(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot, a, lm, u,
                  muscle_set, length, dl, speed, tau, xdot):
    """The muscles' contribution to the right-hand side in one compiled call (Millard2012 sets).

    Path lengths, speeds and ∂l/∂θ (as :func:`path_geometry`), the muscle set's evaluation at
    activations ``a`` and fiber lengths ``lm`` [m], Eq. (3) at excitations ``u``, the joint torques
    ``tau = −(∂l/∂θ)ᵀ F_T`` [N m] and ``xdot = [ȧ, l̇_M]`` into the given arrays.

    Returns
    -------
    (out, clamped) : the evaluation block of :func:`headneck.muscles._numba.evaluate_millard`.
    """
    ms = muscle_set
    return _kernels().muscle_kernel(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, theta_dot,
                            a, lm, u, *ms.compiled_tables(), *ms.compiled_rate_parameters(),
                            length, dl, speed, tau, xdot)


def bushing_partials(rot, jw, support, ancestor, b1, b2, act, n_act, k, d, theta_dot, tau_th, tau_thd):
    """``∂τ/∂θ`` [N m/rad] and ``∂τ/∂θ̇`` [N m s/rad] of the bushings into ``tau_th``, ``tau_thd``
    (see :meth:`headneck.forces.bushings.Bushings.partials`); ``act``/``n_act``: each bushing's joints."""
    _kernels().bushing_partials_kernel(rot, jw, support, ancestor, b1, b2, act, n_act, k, d, theta_dot, tau_th, tau_thd)


def relative_joints(support, b1, b2):
    """Each bushing's joints for :func:`bushing_partials`: ``(act, n_act)``, ``act[i, :n_act[i]]`` the joints that
    move one of its frames (bodies ``b1[i]``, ``b2[i]``) and not the other (``support`` (n_bodies, nv))."""
    m = support[b2] - support[b1]
    cols = [np.nonzero(row)[0] for row in m]
    n_act = np.array([len(cc) for cc in cols], dtype=np.intp)
    act = np.zeros((len(cols), max(1, int(n_act.max()) if len(cols) else 1)), dtype=np.intp)
    for i, cc in enumerate(cols):
        act[i, :len(cc)] = cc
    return act, n_act


def line_partials(rot, org, jw, support, ancestor, point_body, point_local, seg_from, seg_to, seg_elem,
                  tension, pts, dl, dmat, du, seg_w, fb, pb, kmat):
    """The pieces of a line-element Hessian (see :func:`headneck.dynamics._compiled.line_partials_kernel`)."""
    _kernels().line_partials_kernel(rot, org, jw, support, ancestor, point_body, point_local, seg_from, seg_to,
                            seg_elem, tension, pts, dl, dmat, du, seg_w, fb, pb, kmat)


def point_stiffness(jw, support, ancestor, bodies, points, forces, fb, pb, kmat):
    """Geometric stiffness of ground-fixed point forces into ``kmat`` (see
    :func:`headneck.dynamics.partials.fixed_force_stiffness`); ``fb`` (nb, 3), ``pb`` (nb, 3, 3) work arrays."""
    _kernels().point_stiffness_kernel(jw, support, ancestor, bodies, points, forces, fb, pb, kmat)


def muscle_block(rot, org, twist, pb, pl, sf, st, sm, act, lm_state, tables, lmt, vmt, ft, lm, body_w, strain):
    """The muscles on a block of output samples (numpy twin
    :meth:`headneck.forces.muscles.Muscles.block_numpy`): per sample, path points and velocities, MTU lengths
    ``lmt`` [m], strains ``strain`` [-] and speeds ``vmt`` [m/s], the Millard2012 evaluation (tendon force ``ft``
    [N], fiber length ``lm`` [m]) and the tendon forces' body wrenches ``body_w`` (C, n_bodies, 6) [N; N m];
    ``tables`` from :meth:`headneck.muscles.MuscleSet.compiled_tables`, the two output rows and the slack
    lengths [m]."""
    _kernels().muscle_block_kernel(rot, org, twist, pb, pl, sf, st, sm, act, lm_state, *tables, lmt, vmt, ft, lm,
                                   body_w, strain)


def fused_forces():
    """The compiled right-hand side's force kernel, :func:`headneck.dynamics._compiled.forces_kernel`
    (muscles, bushings and the ordered sum of every contributor's generalized force in one call; used by
    :class:`headneck.dynamics.fused.FusedForces`)."""
    return _kernels().forces_kernel


def fused_rhs():
    """The compiled right-hand side after Pinocchio's kinematics, ``crba`` and ``nonLinearEffects``,
    :func:`headneck.dynamics._compiled_rhs.rhs_kernel` (the body placements, the forces of :func:`fused_forces`,
    point forces, the ordered sum, the reduced solve and the state derivative in one call over the packed arguments
    of :func:`fused_plan`; used by :class:`headneck.dynamics.fused.FusedForces`)."""
    from . import _compiled_rhs

    return _compiled_rhs.rhs_kernel


def fused_kept_rhs():
    """The compiled right-hand side on a reduced state (:mod:`headneck.dynamics.reduction`):
    ``(state_kernel, kept_rhs_kernel)`` of :mod:`headneck.dynamics._compiled_rhs` (the full state and joint angles
    before Pinocchio's calls; :func:`fused_rhs` at that state and the kept rows of its rate after them)."""
    from . import _compiled_rhs

    return _compiled_rhs.state_kernel, _compiled_rhs.kept_rhs_kernel


def fused_plan():
    """The constructor of the packed arguments of :func:`fused_rhs` and :func:`fused_jacobian`,
    :func:`headneck.dynamics._compiled_rhs.make_plan`."""
    from . import _compiled_rhs

    return _compiled_rhs.make_plan


def millard_workspace(n):
    """The work arrays of the compiled Millard2012 evaluation of ``n`` muscles
    (:func:`headneck.muscles._numba.millard_workspace`), for the compiled right-hand side's plan."""
    from ..muscles._numba import millard_workspace as workspace

    return workspace(n)


def evaluation_rows():
    """The rows of the compiled Millard2012 evaluation block without derivatives
    (:data:`headneck.muscles._numba.N_VALUES`)."""
    from ..muscles._numba import N_VALUES

    return N_VALUES


def fused_jacobian():
    """The compiled solver Jacobian, ``(jacobian_kernel, jacobian_kernel_fresh)`` of
    :mod:`headneck.dynamics._compiled_jacobian` (the compiled terms' partials, the reduced solve and ``∂ẋ/∂x`` in one
    call; the second its form right after the right-hand side at the same point, with less machine code to load; used
    by :class:`headneck.dynamics.fused.FusedForces`)."""
    from . import _compiled_jacobian

    return _compiled_jacobian.jacobian_kernel, _compiled_jacobian.jacobian_kernel_fresh
