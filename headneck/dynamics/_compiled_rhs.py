"""The compiled right-hand side over one packed argument (numba), behind :func:`headneck.dynamics.kernels.fused_rhs`.

numba unboxes every argument of a call (~0.16 µs an array); the right-hand side's kernel took ~48 of them
(~8 µs a call, ~10 % of the whole right-hand side). A :class:`RhsPlan` holds them once per system: the constant
arrays of the compiled terms (:mod:`headneck.dynamics.fused`), the system's kinematics buffers and the views
over Pinocchio's Data that the Python side updates in place before each call (the frame placements, the joint
Jacobian ``data.J``, the mass matrix ``data.M`` and ``data.nle``), and the output buffers. numba passes it as one
pointer; the kernels read and write the very arrays the plan was built from (no copies).

:func:`rhs_kernel` is the former ``_compiled.rhs_kernel`` on that plan, with the body placements of
:func:`headneck.dynamics._compiled.frame_placements_kernel` folded in, in the same order, but for the muscle
paths: they run over each segment's relative joints (:func:`headneck.dynamics._compiled_paths.path_kernel_sparse`; split by
the end they move, :func:`headneck.dynamics._compiled_paths.path_kernel_ends`),
so the columns of joints that move both ends of a segment are exact zeros where the dense loop summed ~1e-17
residues: the same numbers to rounding, not to the bit. Its numpy twin is
:meth:`headneck.dynamics.system.HeadNeckSystem.rhs_generic`.

Units: SI (m, rad, N, N m).
"""

import math

from numba import njit, types
from numba.extending import intrinsic
from numba.experimental import structref

from ..muscles._numba_bezier import _JIT
from ._compiled import bushings_and_sum, frame_placements_kernel, jac_kernel, muscle_forces_into
from ._compiled_solve import _reduced_solve
from ._compiled_paths import path_kernel_ends

__all__ = ["RhsPlan", "PLAN_FIELDS", "make_plan", "point_forces", "rhs_kernel", "state_kernel", "kept_rhs_kernel"]

#: The plan's fields, in the order of :func:`make_plan`'s arguments. Kinematics: ``omf`` (n_frames, 12) the frame
#: placements (:func:`headneck.dynamics.snapshot.frame_placement_view`), ``frames``/``moving`` the rows and bodies
#: read from it (``view`` is a method name to numba), ``rot`` (nb, 3, 3), ``org`` (nb, 3) [m], ``jw`` (6, nv) Pinocchio's WORLD joint Jacobian,
#: ``support`` (nb, nv), ``jac`` (nb, 6, nv) the body Jacobians, ``ancestor`` (nv, nv), ``G`` (nv, nq),
#: ``thd`` (nv,) [rad/s]; ``M`` (nv, nv) [kg m²] (upper triangle read) and ``c`` (nv,) [N m] Pinocchio's Data
#: of ``crba`` and ``nonLinearEffects``. Muscles (the ``"millard_muscles"`` term): ``m_row`` its row, ``a0`` its
#: first state, its params (:data:`headneck.dynamics.fused.KINDS`), ``m_out`` (15, n) and ``m_clamped`` (n,) the
#: evaluation block of the last call, ``m_w``, ``m_bw``, ``m_cw``, ``m_cids`` its Millard2012 work arrays (and
#: ``m_cs_w``, ``m_cs_i``, ``m_vs_w``, ``m_vs_i`` its solves')
#: (:func:`headneck.muscles._numba.millard_workspace`; the Jacobian at the same point reads them). Bushings: ``b_row`` (-1: none), ``b1``, ``b2``, ``bk``, ``bd``, ``cos_b``,
#: ``b_act``, ``b_nact`` (each bushing's relative joints, for the Jacobian). Point forces: ``p_rows``, ``p_body``,
#: ``p_local`` (k, 3) [m], ``p_force`` (k, 3) [N] (set before each call, or with ``p_along`` formed by the kernels
#: as ``p_mag`` (k,) [N] (set before each call) times ``p_dir`` (k, 3) [-]: :func:`point_forces`). The sum and solve: ``rows``
#: (n_contributors, nv) [N m], ``tau`` (nv,), ``mr`` (nq, nq), ``rhs_r`` (nq,), ``xdot`` (n_states,). The Jacobian:
#: ``dtau_dq``, ``dtau_dv`` (nv, nv) Pinocchio's Data of ``computeRNEADerivatives``, the work arrays ``a_th``,
#: ``a_thd`` (nv, nv) and ``tau_cols`` (nv, n_states). The paths' relative joints: ``seg_runs``, ``m_runs`` (each
#: segment's and each muscle's runs of ``runs``) (:func:`headneck.dynamics.fused.relative_columns`); ``g_ptr``,
#: ``g_rows``: the non-zero entries of ``G`` (:func:`headneck.dynamics.fused.column_rows`). A run on a reduced state
#: (:func:`state_kernel`, :func:`kept_rhs_kernel`): ``keep`` (n_states,) the full state's index of each of the first
#: ``n_keep[0]`` reduced states, ``x_full`` (n_states,) the full state (the others at their constant values), ``xr``
#: and ``xr_dot`` (n_states,) the reduced state and its rate (first ``n_keep[0]`` entries), ``th`` (nv,) [rad] the
#: joint angles ``G q + th0``. The body placements from the joints' (``from_joints``; else from ``omf``): ``omi``
#: (n_joints, 12) Pinocchio's joint placements (:func:`headneck.dynamics.snapshot.joint_placement_view`), ``f_joint``,
#: ``f_local`` each moving body's joint and frame placement in it (:func:`headneck.dynamics.snapshot.frames_on_joints`).
#: Work arrays (overwritten by each call, so that it allocates nothing): ``path_off``, ``path_pts`` (n_points, 3) of the
#: paths (:func:`headneck.dynamics._compiled_paths.path_kernel_ends`), ``chol`` (nq, nq) the Cholesky factor of
#: the reduced solve. The paths' relative joints by the end of the segment they move: ``b_runs``, ``a_runs``, ``end_runs``
#: (:func:`headneck.dynamics.fused.end_columns`, for :func:`headneck.dynamics._compiled_paths.path_kernel_ends`).
PLAN_FIELDS = ("omf", "frames", "moving", "rot", "org", "jw", "support", "jac", "ancestor", "G", "thd", "M", "c",
               "m_row", "a0", "point_body", "point_local", "seg_from", "seg_to", "seg_muscle", "compliant",
               "any_undamped", "coef", "breaks", "ends", "index", "P", "tau_a", "tau_d", "amin", "length", "dl",
               "speed", "xdot_m", "m_out", "m_clamped", "m_w", "m_bw", "m_cw", "m_cids", "m_cs_w", "m_cs_i",
               "m_vs_w", "m_vs_i", "b_row", "b1", "b2", "bk", "bd", "cos_b", "b_act", "b_nact",
               "p_rows", "p_body", "p_local", "p_force", "p_along", "p_mag", "p_dir", "rows", "tau", "mr", "rhs_r", "xdot", "dtau_dq", "dtau_dv",
               "a_th", "a_thd", "tau_cols", "seg_runs", "m_runs", "runs", "g_ptr", "g_rows", "keep", "n_keep", "x_full", "xr",
               "xr_dot", "th", "th0", "omi", "f_joint", "f_local", "from_joints", "path_off", "path_pts", "chol",
               "b_runs", "a_runs", "end_runs")


@structref.register
class RhsPlanType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class RhsPlan(structref.StructRefProxy):
    """The packed arguments of :func:`rhs_kernel` and :func:`headneck.dynamics._compiled_jacobian.jacobian_kernel`
    (:data:`PLAN_FIELDS`); built by :func:`make_plan`, opaque to Python. It holds borrowed views of its arrays
    (:func:`_borrowed`), valid only while the arrays live: the Python object that :func:`make_plan` returned keeps them
    in its ``keeps`` attribute (set by :meth:`headneck.dynamics.fused.FusedForces.bind`), so whatever holds that object
    holds the memory. A plan boxed again from compiled code is a new object without them: do not return a plan from a
    kernel."""


structref.define_proxy(RhsPlan, RhsPlanType, list(PLAN_FIELDS))


@intrinsic
def _borrowed(typingctx, arr):
    """A borrowed view of an array inside compiled code: the same memory (data, shape, strides) with no NRT meminfo
    and parent, so numba's reference counts on it (an atomic add and subtract each time a kernel reads it from the plan
    or passes it to another function: perf showed ~15 % of the compiled right-hand side in them) are a null check. The
    memory stays valid only while the array it came from lives (and, for a view without a ``base`` such as
    Pinocchio's ``data.M``, the object that owns its memory): the plan's Python object keeps both (:class:`RhsPlan`)."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(arr)(context, builder)
        context.populate_array(dst, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize,
                               meminfo=None)
        return dst._getvalue()

    return arr(arr), codegen


_b = _borrowed  # its short name in make_plan


@njit(**_JIT)
def make_plan(omf, frames, moving, rot, org, jw, support, jac, ancestor, G, thd, M, c, m_row, a0, point_body,
              point_local, seg_from, seg_to, seg_muscle, compliant, any_undamped, coef, breaks, ends, index, P, tau_a,
              tau_d, amin, length, dl, speed, xdot_m, m_out, m_clamped, m_w, m_bw, m_cw, m_cids, m_cs_w, m_cs_i, m_vs_w,
              m_vs_i, b_row, b1, b2, bk, bd, cos_b, b_act, b_nact, p_rows, p_body, p_local, p_force, p_along, p_mag, p_dir, rows, tau, mr, rhs_r, xdot, dtau_dq, dtau_dv, a_th, a_thd, tau_cols,
              seg_runs, m_runs, runs, g_ptr, g_rows, keep, n_keep, x_full, xr, xr_dot, th, th0, omi, f_joint, f_local,
              from_joints, path_off, path_pts, chol, b_runs, a_runs, end_runs):
    """The :class:`RhsPlan` of these arrays (held, not copied; compiled and cached like the kernels, so a process
    does not compile the plan's constructor), each held as a borrowed view (:func:`_borrowed`: the caller keeps the
    arrays alive for the plan's life: :meth:`headneck.dynamics.fused.FusedForces.bind` stores them on the returned
    plan)."""
    return RhsPlan(_b(omf), _b(frames), _b(moving), _b(rot), _b(org), _b(jw), _b(support), _b(jac), _b(ancestor),
                   _b(G), _b(thd), _b(M), _b(c), m_row, a0, _b(point_body), _b(point_local), _b(seg_from), _b(seg_to),
                   _b(seg_muscle), compliant, any_undamped, _b(coef), _b(breaks), _b(ends), _b(index), _b(P),
                   _b(tau_a), _b(tau_d), _b(amin), _b(length), _b(dl), _b(speed), _b(xdot_m), _b(m_out), _b(m_clamped),
                   _b(m_w), _b(m_bw), _b(m_cw), _b(m_cids), _b(m_cs_w), _b(m_cs_i), _b(m_vs_w), _b(m_vs_i), b_row,
                   _b(b1), _b(b2), _b(bk), _b(bd), _b(cos_b), _b(b_act), _b(b_nact), _b(p_rows), _b(p_body),
                   _b(p_local), _b(p_force), p_along, _b(p_mag), _b(p_dir), _b(rows), _b(tau), _b(mr), _b(rhs_r),
                   _b(xdot), _b(dtau_dq), _b(dtau_dv), _b(a_th), _b(a_thd), _b(tau_cols), _b(seg_runs), _b(m_runs),
                   _b(runs), _b(g_ptr), _b(g_rows), _b(keep), _b(n_keep), _b(x_full), _b(xr), _b(xr_dot), _b(th),
                   _b(th0), _b(omi), _b(f_joint), _b(f_local), from_joints, _b(path_off), _b(path_pts), _b(chol),
                   _b(b_runs), _b(a_runs), _b(end_runs))


@njit(**_JIT)
def joint_frame_placements(omi, joints, local, moving, rot, org, jw, support, jac):
    """The moving bodies' rotations [-] and origins [m] ``oMf = oMi[joint] * placement`` from Pinocchio's joint
    placements ``omi`` (n_joints, 12; per joint its rotation column-major, then its translation) and each body frame's
    joint ``joints[k]`` and placement in it ``local[k]`` (the same layout), into ``rot``, ``org`` (rows ``moving``), then
    the bodies' world Jacobians (:func:`headneck.dynamics._compiled.jac_kernel`). The products in the order of
    Pinocchio's ``updateFramePlacements`` (Eigen's 3 x 3 products, ``(r0 s0 + r1 s1) + r2 s2``): the same numbers
    (checked bit for bit on 28,000 placements of the HYOID model); its numpy twin is
    :meth:`headneck.dynamics.system.HeadNeckSystem.snapshot`'s reads of ``data.oMf``."""
    for k in range(moving.shape[0]):
        b = moving[k]
        j = joints[k]
        p0, p1, p2 = local[k, 9], local[k, 10], local[k, 11]
        for i in range(3):
            a0, a1, a2 = omi[j, i], omi[j, 3 + i], omi[j, 6 + i]
            for c in range(3):
                rot[b, i, c] = (a0 * local[k, 3 * c] + a1 * local[k, 3 * c + 1]) + a2 * local[k, 3 * c + 2]
            org[b, i] = ((a0 * p0 + a1 * p1) + a2 * p2) + omi[j, 9 + i]
    jac_kernel(jw, org, support, jac)


@njit(**_JIT)
def point_forces(p):
    """With ``p.p_along``: the point forces ``p.p_force`` [N] = magnitude ``p.p_mag`` times direction ``p.p_dir`` (the
    products ``magnitude * direction`` of the terms' ``inputs``)."""
    if p.p_along:
        f, mag, d = p.p_force, p.p_mag, p.p_dir
        for r in range(f.shape[0]):
            for i in range(3):
                f[r, i] = mag[r] * d[r, i]


@njit(**_JIT)
def rhs_kernel(p, x, u, placements):
    """The whole compiled right-hand side after Pinocchio's kinematics, ``crba`` (``p.M``, upper triangle) and
    ``nonLinearEffects`` (``p.c``, with the uniform fields of the contributors that state one), at the state ``x``
    with the muscles' excitation ``u`` [-]: with ``placements`` first the moving bodies' placements and Jacobians
    from ``p.omi`` (:func:`joint_frame_placements`, when ``p.from_joints``) or ``p.omf``
    (:func:`headneck.dynamics._compiled.frame_placements_kernel`) and ``p.jw`` (False: the snapshot wrote them); the point forces ``J_pᵀ [F; r × F]`` into their rows; the muscles and bushings
    (:func:`headneck.dynamics._compiled.forces_kernel`'s parts, the paths on their relative joints
    (:func:`headneck.dynamics._compiled_paths.path_kernel_ends`); the evaluation block goes to ``p.m_out``,
    ``p.m_clamped``) and the ordered sum ``p.tau`` of ``p.rows``; the reduced solve ``M_r q̈ = Gᵀ (τ − c)``
    (``p.mr``) and ``p.xdot``: ``[q̇, q̈]``, the muscles' ``xdot_m`` at ``a0`` (the other contributors' state rates
    are written before the call). Returns ``(True when M_r was positive definite, the smallest of p.cos_b``
    (numpy's ``min``; inf without bushings))."""
    if placements:
        if p.from_joints:
            joint_frame_placements(p.omi, p.f_joint, p.f_local, p.moving, p.rot, p.org, p.jw, p.support, p.jac)
        else:
            frame_placements_kernel(p.omf, p.frames, p.moving, p.rot, p.org, p.jw, p.support, p.jac)
    rot, jac, rows = p.rot, p.jac, p.rows
    point_forces(p)
    p_body, p_local, p_force, p_rows = p.p_body, p.p_local, p.p_force, p.p_rows
    nv = jac.shape[2]
    for r in range(p_rows.shape[0]):
        b = p_body[r]
        row = rows[p_rows[r]]
        f0, f1, f2 = p_force[r, 0], p_force[r, 1], p_force[r, 2]
        l0, l1, l2 = p_local[r, 0], p_local[r, 1], p_local[r, 2]
        r0 = rot[b, 0, 0] * l0 + rot[b, 0, 1] * l1 + rot[b, 0, 2] * l2
        r1 = rot[b, 1, 0] * l0 + rot[b, 1, 1] * l1 + rot[b, 1, 2] * l2
        r2 = rot[b, 2, 0] * l0 + rot[b, 2, 1] * l1 + rot[b, 2, 2] * l2
        w3, w4, w5 = r1 * f2 - r2 * f1, r2 * f0 - r0 * f2, r0 * f1 - r1 * f0
        for j in range(nv):
            row[j] = (f0 * jac[b, 0, j] + f1 * jac[b, 1, j] + f2 * jac[b, 2, j]
                      + w3 * jac[b, 3, j] + w4 * jac[b, 4, j] + w5 * jac[b, 5, j])
    n = u.shape[0]
    a0 = p.a0
    a = x[a0:a0 + n]
    compliant = p.compliant
    length, dl, speed = p.length, p.dl, p.speed
    path_kernel_ends(rot, p.org, jac, p.point_body, p.point_local, p.seg_from, p.seg_to, p.seg_muscle, p.b_runs,
                     p.a_runs, p.end_runs, p.m_runs, p.runs, p.thd, length, dl, speed, p.path_off, p.path_pts)
    muscle_forces_into(length, dl, speed, a, x[a0 + n:a0 + 2 * n] if compliant else a, u, compliant, p.any_undamped,
                       p.coef, p.breaks, p.ends, p.index, p.P, p.tau_a, p.tau_d, p.amin, rows[p.m_row], p.xdot_m,
                       p.m_out, p.m_clamped,
                       (p.m_w, p.m_bw, p.m_cw, p.m_cids, p.m_cs_w, p.m_cs_i, p.m_vs_w, p.m_vs_i))
    bushings_and_sum(rot, jac, p.thd, p.b_row, p.b1, p.b2, p.b_act, p.b_nact, p.bk, p.bd, p.cos_b, rows, p.tau)
    xdot, xdot_m = p.xdot, p.xdot_m
    nq = p.G.shape[1]
    for i in range(nq):
        xdot[i] = x[nq + i]
    ok = _reduced_solve(p.M, p.c, p.G, p.g_ptr, p.g_rows, p.tau, p.mr, p.rhs_r, xdot[nq:2 * nq], p.chol)
    for i in range(xdot_m.shape[0]):
        xdot[a0 + i] = xdot_m[i]
    # the bushings' smallest cosine of the middle angle, as numpy's min (a NaN gives NaN), for their check
    cos_b = p.cos_b
    lowest = math.inf
    for i in range(cos_b.shape[0]):
        v = cos_b[i]
        if v != v:
            lowest = v
            break
        lowest = min(lowest, v)
    return ok, lowest


@njit(**_JIT)
def state_kernel(p):
    """The full state ``p.x_full`` of the reduced state ``p.xr`` (its first ``p.n_keep[0]`` entries at the rows
    ``p.keep``; the other rows keep their constant values) and the joint angles ``p.th`` = G q + θ0 [rad] and rates
    ``p.thd`` = G q̇ [rad/s] that Pinocchio's calls take, over ``G``'s non-zeros in column order (numpy's ``G @ q``
    adds the products with the zeros too: the same numbers where each row of ``G`` has one non-zero, as in the
    HYOID model, else equal to rounding)."""
    keep, x, xr = p.keep, p.x_full, p.xr
    for i in range(p.n_keep[0]):
        x[keep[i]] = xr[i]
    G, g_ptr, g_rows, th, thd, th0 = p.G, p.g_ptr, p.g_rows, p.th, p.thd, p.th0
    nq = G.shape[1]
    for j in range(th.shape[0]):
        th[j] = 0.0
        thd[j] = 0.0
    for i in range(nq):
        qi = x[i]
        vi = x[nq + i]
        for a in range(g_ptr[i], g_ptr[i + 1]):
            r = g_rows[a]
            th[r] += G[r, i] * qi
            thd[r] += G[r, i] * vi
    for j in range(th.shape[0]):
        th[j] += th0[j]


@njit(**_JIT)
def kept_rhs_kernel(p, u):
    """:func:`rhs_kernel` at the full state ``p.x_full`` of :func:`state_kernel` (the placements from ``p.omi`` or
    ``p.omf``, as :func:`rhs_kernel` reads them),
    then the reduced state's rate ``p.xr_dot`` = ``p.xdot[p.keep]`` (first ``p.n_keep[0]`` entries); returns
    :func:`rhs_kernel`'s result."""
    ok, lowest = rhs_kernel(p, p.x_full, u, True)
    keep, xdot, out = p.keep, p.xdot, p.xr_dot
    for i in range(p.n_keep[0]):
        out[i] = xdot[keep[i]]
    return ok, lowest
