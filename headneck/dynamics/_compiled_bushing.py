"""The compiled form of the bushing law (numpy law: :func:`headneck.forces.bushings.bushing_moment`),
written once and called by both compiled kernels that need it: the right-hand side's
:func:`headneck.dynamics._compiled.bushing_kernel` (and so the fused kernels) and the outputs' block kernel
:func:`headneck.forces.bushings.block_kernel`. Small ``njit`` functions.
"""

import math

from numba import njit

from ..muscles._numba_bezier import _JIT


@njit(**_JIT)
def n_xyz(cb, sb, cc, sc):
    """The first two columns of OpenSim's N(q_b) for X-Y-Z body-fixed angles (the third is e_z),
    from cos/sin of the middle (b) and last (c) angle: ``n00, n01, n10, n11, n20, n21``."""
    return cc / cb, -sc / cb, sc, cc, -sb * cc / cb, sb * sc / cb


@njit(**_JIT)
def _r12(rot, p, c, a, e):
    """Entry ``(a, e)`` of ``R_12 = R_pᵀ R_c`` (``rot`` (n_bodies, 3, 3))."""
    return rot[p, 0, a] * rot[c, 0, e] + rot[p, 1, a] * rot[c, 1, e] + rot[p, 2, a] * rot[c, 2, e]


@njit(**_JIT)
def deflection(rot, p, c):
    """Body-fixed X-Y-Z angles (a, b, c) [rad] of ``R_12 = R_pᵀ R_c = Rx(a) Ry(b) Rz(c)`` (``rot``
    (n_bodies, 3, 3)), from the five entries of ``R_12`` they read (no work array: numba counts references to one
    at every call)."""
    return (math.atan2(-_r12(rot, p, c, 1, 2), _r12(rot, p, c, 2, 2)),
            math.asin(min(1.0, max(-1.0, _r12(rot, p, c, 0, 2)))),
            math.atan2(-_r12(rot, p, c, 0, 1), _r12(rot, p, c, 0, 0)))


@njit(**_JIT)
def bushing_moment_core(rot, p, c, wx, wy, wz, k, d, i):
    """One bushing (frame1 on body ``p``, frame2 on body ``c`` of ``rot`` (n_bodies, 3, 3)): the
    deflection ``q_b`` (:func:`deflection`), its rate ``q̇_b = N(q_b) R_2ᵀ ω_12`` from the relative angular
    velocity ``(wx, wy, wz)`` = ω_2 − ω_1 [rad/s] (ground frame), ``f = −K q_b − D q̇_b`` with row ``i`` of ``k``
    (n, 3) [N m/rad] and of ``d`` (n, 3) [N m s/rad], and the moment ``R_2 Nᵀ f`` on frame2 [N m] (ground frame).
    Returns (cos of the middle angle, moment x, y, z)."""
    qa, qb, qc = deflection(rot, p, c)
    # relative angular velocity in frame2
    w2x = rot[c, 0, 0] * wx + rot[c, 1, 0] * wy + rot[c, 2, 0] * wz
    w2y = rot[c, 0, 1] * wx + rot[c, 1, 1] * wy + rot[c, 2, 1] * wz
    w2z = rot[c, 0, 2] * wx + rot[c, 1, 2] * wy + rot[c, 2, 2] * wz
    cb, sb, cc, sc = math.cos(qb), math.sin(qb), math.cos(qc), math.sin(qc)
    n00, n01, n10, n11, n20, n21 = n_xyz(cb, sb, cc, sc)
    qda = n00 * w2x + n01 * w2y
    qdb = n10 * w2x + n11 * w2y
    qdc = n20 * w2x + n21 * w2y + w2z
    fa = -k[i, 0] * qa - d[i, 0] * qda
    fb = -k[i, 1] * qb - d[i, 1] * qdb
    fc = -k[i, 2] * qc - d[i, 2] * qdc
    # moment on frame2's body: R_2 Nᵀ f
    mx = n00 * fa + n10 * fb + n20 * fc
    my = n01 * fa + n11 * fb + n21 * fc
    mz = fc
    gx = rot[c, 0, 0] * mx + rot[c, 0, 1] * my + rot[c, 0, 2] * mz
    gy = rot[c, 1, 0] * mx + rot[c, 1, 1] * my + rot[c, 1, 2] * mz
    gz = rot[c, 2, 0] * mx + rot[c, 2, 1] * my + rot[c, 2, 2] * mz
    return cb, gx, gy, gz
