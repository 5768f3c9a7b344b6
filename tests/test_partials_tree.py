"""The partials on a branched kinematic tree (the HYOID model is one chain, so the rest of the suite
never sees two branches): a 5-joint RX/RY/RZ tree built in Pinocchio, 1 -> 2 -> 3 and 1 -> 4 -> 5,
with the forces and elements spanning both branches. References: central differences of the
same functions (the definition of the derivative)."""

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from headneck import kernels
from headneck.dynamics import Bushings
from headneck.dynamics.snapshot import body_jacobians_numpy
from headneck.partials import LinePaths, fixed_force_stiffness, fixed_force_stiffness_numpy


@pytest.fixture(scope="module")
def tree():
    rng = np.random.default_rng(3)
    pm = pin.Model()
    axes = [pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ()]
    for k, parent in enumerate([0, 1, 2, 1, 4]):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3)), rng.uniform(-0.1, 0.1, 3))
        j = pm.addJoint(parent, axes[k % 3], placement, f"j{k}")
        pm.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    nb, nv = pm.njoints - 1, pm.nv
    support, ancestor = np.zeros((nb, nv)), np.zeros((nv, nv))
    for j in range(1, pm.njoints):
        for k in pm.supports[j]:
            if k > 0:
                support[j - 1, pm.joints[k].idx_v] = 1.0
                ancestor[pm.joints[k].idx_v, pm.joints[j].idx_v] = 1.0
    data = pm.createData()

    def snap(th, thd=None):
        """A Snapshot-like view of the tree's kinematics (body b = joint b + 1)."""
        pin.computeJointJacobians(pm, data, th)
        rot = np.array([data.oMi[j].rotation for j in range(1, pm.njoints)])
        org = np.array([data.oMi[j].translation for j in range(1, pm.njoints)])
        jw = data.J.copy()
        jac = body_jacobians_numpy(jw, org, support)
        return SimpleNamespace(t=0.0, jac_world=jw, support=support, ancestor=ancestor, rot=rot, org=org,
                               jac=jac, theta=th, theta_dot=np.zeros(nv) if thd is None else thd)

    return SimpleNamespace(nv=nv, snap=snap, rng=rng)


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_fixed_force_stiffness_on_a_tree(tree):
    """K(f) equals second differences of the work Σ f·p(θ) of forces on both branches (h = 1e-4)."""
    rng, nv = tree.rng, tree.nv
    th = rng.uniform(-1, 1, nv)
    bodies = np.array([2, 4, 1, 3])
    local = rng.normal(scale=0.05, size=(4, 3))
    f = rng.normal(scale=100.0, size=(4, 3))

    def points(t):
        s = tree.snap(t)
        return s, np.einsum("nij,nj->ni", s.rot[bodies], local) + s.org[bodies]

    s, p = points(th)
    h = 1e-4
    ref = np.empty((nv, nv))
    for i in range(nv):
        for j in range(nv):
            ei, ej = np.eye(nv)[i] * h, np.eye(nv)[j] * h
            ref[i, j] = sum(sg * np.sum(f * points(th + si * ei + sj * ej)[1])
                            for si, sj, sg in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))) / (4 * h * h)
    assert _rel(fixed_force_stiffness(s, bodies, p, f), ref) < 1e-6
    assert _rel(fixed_force_stiffness_numpy(s, bodies, p, f), ref) < 1e-6


def test_line_hessian_across_branches(tree):
    """A line element from one branch to the other: Σ w ∂²l/∂θ² (numpy and compiled) and
    (∂²l/∂θ²) θ̇ equal differences of ∂l/∂θ."""
    rng, nv = tree.rng, tree.nv
    th, thd = rng.uniform(-1, 1, nv), rng.normal(size=nv)
    paths = LinePaths([2, 4, 4, 1], rng.normal(scale=0.05, size=(4, 3)), [0, 2], [1, 3], [0, 1], 2)
    w = np.array([50.0, 80.0])
    s = tree.snap(th, thd)
    geo = paths.geometry(s)
    h = 1e-6
    ref, ref_hv = np.empty((nv, nv)), np.empty((2, nv))
    for j in range(nv):
        e = np.eye(nv)[j] * h
        dp, dm = paths.geometry(tree.snap(th + e)).dl, paths.geometry(tree.snap(th - e)).dl
        ref[:, j] = w @ (dp - dm) / (2 * h)
        ref_hv[:, j] = (dp - dm) @ thd / (2 * h)
    assert _rel(paths.weighted_hessian(s, geo, w), ref) < 1e-6
    if kernels.available():  # the compiled twin (numba)
        assert _rel(paths._weighted_hessian_compiled(s, w)[1], ref) < 1e-6
    assert _rel(paths.hessian_times(s, geo, thd), ref_hv) < 1e-6


def test_bushing_partials_across_branches(tree):
    """A bushing between the two branches (its joints move one frame or the other: m = ±1) and one
    along a branch: ∂τ/∂θ and ∂τ/∂θ̇ (numpy and compiled) equal differences of the torques."""
    rng, nv = tree.rng, tree.nv
    bus = Bushings.__new__(Bushings)  # the parameters set by hand: the tree has no bushings.csv
    bus.b1, bus.b2, bus.names = np.array([2, 1]), np.array([4, 2]), ("across", "along")
    bus.k, bus.d = rng.uniform(10, 50, (2, 3)), rng.uniform(0.5, 2.0, (2, 3))
    bus._act = None
    th, thd = rng.uniform(-0.3, 0.3, nv), rng.normal(size=nv)
    bus._compiled = False
    p_np = bus.partials_numpy(tree.snap(th, thd))
    bus._compiled = kernels.available()  # the compiled twin when numba is there
    p_c = bus.partials(tree.snap(th, thd), None)
    h = 1e-6
    d_th, d_thd = np.empty((nv, nv)), np.empty((nv, nv))
    for j in range(nv):
        e = np.eye(nv)[j] * h
        d_th[:, j] = (bus.torques_numpy(tree.snap(th + e, thd))[0] - bus.torques_numpy(tree.snap(th - e, thd))[0]) / (2 * h)
        d_thd[:, j] = (bus.torques_numpy(tree.snap(th, thd + e))[0] - bus.torques_numpy(tree.snap(th, thd - e))[0]) / (2 * h)
    for p in (p_np, p_c):
        assert _rel(p.tau_theta, d_th) < 1e-6
        assert _rel(p.tau_theta_dot, d_thd) < 1e-6


def test_cross_into_a_strided_out_gives_the_same_bits():
    """partials.cross(a, b, out=...) writes the returned product's bytes into ``out`` (here rows of a larger array,
    as the impact's moment rows), and np.cross's values to rounding."""
    from headneck.dynamics.partials import cross

    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(9, 3)), rng.normal(size=(9, 3))
    host = np.full((9, 4, 6), np.nan)
    got = cross(a, b, out=host[:, 2, 3:])
    assert got is not None and np.shares_memory(got, host)
    assert host[:, 2, 3:].tobytes() == cross(a, b).tobytes()
    assert np.isnan(host[:, 2, :3]).all() and np.isnan(host[:, :2]).all()
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=1e-15, atol=1e-15)
