"""The compiled form of straight-segment path geometry (numpy law:
:func:`headneck.dynamics.partials.line_geometry`), shared by the kernels of
:mod:`headneck.dynamics._compiled` that need it: world points, segment lengths and unit directions,
point velocities and Jacobian columns. Small ``njit`` functions called inside the kernels' loops.
"""

import math

import numpy as np

from numba import njit

from ..muscles._numba_bezier import _JIT


@njit(**_JIT)
def body_points(rot, org, point_body, point_local, off, pts):
    """Each path point's offset from its body's origin ``off`` = R_b x_p and its position ``pts`` = off + o_b
    (n_points, 3) [m], ground frame (compiled form of the points of
    :func:`headneck.dynamics.partials.line_geometry`)."""
    for p in range(point_body.shape[0]):
        b = point_body[p]
        x0, x1, x2 = point_local[p, 0], point_local[p, 1], point_local[p, 2]
        for i in range(3):
            off[p, i] = rot[b, i, 0] * x0 + rot[b, i, 1] * x1 + rot[b, i, 2] * x2
            pts[p, i] = off[p, i] + org[b, i]


@njit(**_JIT)
def segment(pts, a, b):
    """Length [m] and unit direction (three floats) of the segment from point ``a`` to point ``b`` of
    ``pts`` (n_points, 3) [m] (compiled form of ``seg_len``, ``u`` of
    :func:`headneck.dynamics.partials.line_geometry`)."""
    d0 = pts[b, 0] - pts[a, 0]
    d1 = pts[b, 1] - pts[a, 1]
    d2 = pts[b, 2] - pts[a, 2]
    ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return ln, d0 / ln, d1 / ln, d2 / ln


@njit(**_JIT)
def cross(a0, a1, a2, b0, b1, b2):
    """a × b (three floats)."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(**_JIT)
def point_motion(v0, v1, v2, w0, w1, w2, p0, p1, p2):
    """``v + ω × p``: the velocity [m/s] (or Jacobian column [m/rad]) of the point ``p`` [m] of a body
    whose motion is ``(v, ω)`` at the point p is measured from (compiled form of
    :func:`headneck.dynamics.partials.point_jacobians`)."""
    return v0 + w1 * p2 - w2 * p1, v1 + w2 * p0 - w0 * p2, v2 + w0 * p1 - w1 * p0





@njit(**_JIT)
def segment_column(jw, k, pts, a, c, sa, sc):
    """Column ``k`` of a segment's ``D_s = J_p,c − J_p,a`` [m/rad] (three floats): ``J_p = v0 + ω × p`` of joint
    ``k`` (``jw`` (6, nv) the WORLD joint Jacobian) at each end ``a``, ``c`` of ``pts`` [m], on the joints moving
    that end's body (``sa``, ``sc`` the two bodies' support of joint ``k``)."""
    v0, v1, v2 = jw[0, k], jw[1, k], jw[2, k]
    w0, w1, w2 = jw[3, k], jw[4, k], jw[5, k]
    jc0, jc1, jc2 = point_motion(v0, v1, v2, w0, w1, w2, pts[c, 0], pts[c, 1], pts[c, 2])
    ja0, ja1, ja2 = point_motion(v0, v1, v2, w0, w1, w2, pts[a, 0], pts[a, 1], pts[a, 2])
    return jc0 * sc - ja0 * sa, jc1 * sc - ja1 * sa, jc2 * sc - ja2 * sa

@njit(**_JIT)
def _gradient_component(fb, pb, ba, bc, pts, a, c, i, ui):
    """Component ``i`` of :func:`add_point_gradients` (``ui`` = T u_i)."""
    fb[bc, i] += ui
    fb[ba, i] -= ui
    for j in range(3):
        pb[bc, i, j] += ui * pts[c, j]
        pb[ba, i, j] -= ui * pts[a, j]


@njit(**_JIT)
def add_point_gradients(fb, pb, ba, bc, pts, a, c, t, u0, u1, u2):
    """A segment's weighted point gradients summed per body: ``+T u`` at its end ``c`` (on body ``bc``), ``−T u`` at
    its start ``a`` (body ``ba``) into ``fb`` (n_bodies, 3) [N], and ``f pᵀ`` into ``pb`` (n_bodies, 3, 3) [N m]
    (``pts`` the world points [m], ``t`` the tension [N], ``u`` the unit direction). Unrolled over the three
    components: a tuple indexed in a loop cost numba about as much as the rest of the segment's work."""
    _gradient_component(fb, pb, ba, bc, pts, a, c, 0, u0 * t)
    _gradient_component(fb, pb, ba, bc, pts, a, c, 1, u1 * t)
    _gradient_component(fb, pb, ba, bc, pts, a, c, 2, u2 * t)

@njit(**_JIT)
def path_kernel_sparse(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, seg_runs, m_runs, runs,
                       theta_dot, length, dl, speed):
    """:func:`headneck.dynamics._compiled.path_kernel` (MTU lengths ``length`` [m], ``dl`` = ∂l/∂θ [m/rad], speeds
    ``speed`` [m/s]) on each segment's relative joints only, as runs of consecutive joints ``runs`` (r, 2) (start,
    stop; unsigned, so that the loops over a run index without numba's negative-index wrap): ``runs[seg_runs[s, 0]:seg_runs[s, 1]]`` the joints that move one end of segment ``s`` and not the other,
    ``runs[m_runs[m, 0]:m_runs[m, 1]]`` their union over muscle ``m``'s segments
    (:func:`headneck.dynamics.fused.relative_columns`). A joint that moves both ends turns the segment rigidly
    (``u · (ω × (p_b − p_a)) = 0``), so its column is exactly zero here where a dense loop sums rounding residues
    (~1e-17 m/rad); on the relative columns the same operations in the same order (the other end's Jacobian terms
    are exact zeros there)."""
    off = np.empty((point_body.shape[0], 3))
    pts = np.empty((point_body.shape[0], 3))
    _start_paths(rot, org, point_body, point_local, off, pts, length, dl)
    for s in range(seg_from.shape[0]):
        m, ia, ib, u0, u1, u2, cb0, cb1, cb2, ca0, ca1, ca2 = _segment_terms(s, seg_from, seg_to, seg_muscle,
                                                                             point_body, off, pts, length)
        for r in range(seg_runs[s, 0], seg_runs[s, 1]):
            for k in range(runs[r, 0], runs[r, 1]):
                dl[m, k] += (u0 * (jac[ib, 0, k] - jac[ia, 0, k]) + u1 * (jac[ib, 1, k] - jac[ia, 1, k])
                             + u2 * (jac[ib, 2, k] - jac[ia, 2, k])
                             + cb0 * jac[ib, 3, k] + cb1 * jac[ib, 4, k] + cb2 * jac[ib, 5, k]
                             - ca0 * jac[ia, 3, k] - ca1 * jac[ia, 4, k] - ca2 * jac[ia, 5, k])
    _path_speeds(m_runs, runs, dl, theta_dot, speed)


@njit(**_JIT)
def _segment_terms(s, seg_from, seg_to, seg_muscle, point_body, off, pts, length):
    """Segment ``s``'s part of the path kernels before their loops over joints: its length added to ``length[m]`` of
    its muscle ``m``; returns ``m``, its end bodies ``(ia, ib)`` (start, end), its unit direction ``u`` and ``off_end × u``, ``off_start × u``:
    ``u·(J_p,b − J_p,a)`` with ``J_p = J_v + ω × r`` (:func:`point_motion`, LOCAL_WORLD_ALIGNED body Jacobians,
    ``r = off``) projected on ``u`` before the loop over joints is ``u·J_v + (r × u)·ω`` (9 products per joint
    instead of 15)."""
    a = seg_from[s]
    b = seg_to[s]
    m = seg_muscle[s]
    ln, u0, u1, u2 = segment(pts, a, b)
    length[m] += ln
    cb0, cb1, cb2 = cross(off[b, 0], off[b, 1], off[b, 2], u0, u1, u2)
    ca0, ca1, ca2 = cross(off[a, 0], off[a, 1], off[a, 2], u0, u1, u2)
    return m, point_body[a], point_body[b], u0, u1, u2, cb0, cb1, cb2, ca0, ca1, ca2


@njit(**_JIT)
def _start_paths(rot, org, point_body, point_local, off, pts, length, dl):
    """``length`` and ``dl`` zeroed (the sums of the path kernels start from 0.0), the points' offsets ``off`` and
    positions ``pts`` [m] (:func:`body_points`)."""
    body_points(rot, org, point_body, point_local, off, pts)
    for m in range(length.shape[0]):
        length[m] = 0.0
        for k in range(dl.shape[1]):
            dl[m, k] = 0.0


@njit(**_JIT)
def _path_speeds(m_runs, runs, dl, theta_dot, speed):
    """``speed[m]`` [m/s] = Σ_k ``dl[m, k] theta_dot[k]`` over muscle ``m``'s runs of joints (in order)."""
    for m in range(speed.shape[0]):
        acc = 0.0
        for r in range(m_runs[m, 0], m_runs[m, 1]):
            for k in range(runs[r, 0], runs[r, 1]):
                acc += dl[m, k] * theta_dot[k]
        speed[m] = acc


@njit(**_JIT)
def path_kernel_ends(rot, org, jac, point_body, point_local, seg_from, seg_to, seg_muscle, b_runs, a_runs, end_runs,
                     m_runs, runs, theta_dot, length, dl, speed, off, pts):
    """:func:`path_kernel_sparse` with each segment's relative joints split by the end they move: the joints of
    ``end_runs[b_runs[s, 0]:b_runs[s, 1]]`` move its end ``seg_to[s]`` only, those of ``end_runs[a_runs[s, 0]:a_runs[s,
    1]]`` its start ``seg_from[s]`` only (:func:`headneck.dynamics.fused.end_columns`; ``m_runs``, ``runs`` as there,
    for the speeds). On such a joint the other end's Jacobian entries are zeros (its support, 0.0, multiplies them), so
    its terms of :func:`path_kernel_sparse`'s sum (``u_i (0 − J_i)`` or ``u_i (J_i − 0)``, ``c_i 0``) are left out
    here: the other terms in the same order give the same numbers (adding a zero to a non-zero sum is exact; only an
    entry whose every term is zero could differ, in the sign of that zero), with about half the operations a joint
    (the right-hand side's path loop ~1.5x faster). ``off``, ``pts`` (n_points, 3): work arrays (:func:`body_points`'
    offsets and points [m], overwritten; the compiled right-hand side's plan keeps them, so a call allocates nothing)."""
    _start_paths(rot, org, point_body, point_local, off, pts, length, dl)
    for s in range(seg_from.shape[0]):
        m, ia, ib, u0, u1, u2, cb0, cb1, cb2, ca0, ca1, ca2 = _segment_terms(s, seg_from, seg_to, seg_muscle,
                                                                             point_body, off, pts, length)
        _add_end_columns(dl[m], jac[ib], end_runs, b_runs[s, 0], b_runs[s, 1], u0, u1, u2, cb0, cb1, cb2)
        # u (0 − J) − ca·ω as (−u)·J + (−ca)·ω: the same numbers (a negated factor negates the product exactly, and
        # x − y is x + (−y))
        _add_end_columns(dl[m], jac[ia], end_runs, a_runs[s, 0], a_runs[s, 1], -u0, -u1, -u2, -ca0, -ca1, -ca2)
    _path_speeds(m_runs, runs, dl, theta_dot, speed)


@njit(**_JIT)
def _add_end_columns(dl_m, jac_b, runs, r0, r1, c0, c1, c2, c3, c4, c5):
    """``dl_m[k]`` += ``c · jac_b[:, k]`` (in the order of the six rows) over the joints of ``runs[r0:r1]``: ``dl_m``
    one muscle's path-length derivatives [m/rad], ``jac_b`` a body's (6, n_joints) Jacobian [linear rows 0-2 m/rad,
    angular rows 3-5 rad/rad], ``c0..c5`` the segment end's factors [c0-c2: 1, c3-c5: m]."""
    for r in range(r0, r1):
        for k in range(runs[r, 0], runs[r, 1]):
            dl_m[k] += (c0 * jac_b[0, k] + c1 * jac_b[1, k] + c2 * jac_b[2, k]
                        + c3 * jac_b[3, k] + c4 * jac_b[4, k] + c5 * jac_b[5, k])
