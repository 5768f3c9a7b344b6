"""The derived outputs' fused pass on lanes (:mod:`headneck.simulation.tree_lanes`) gives bit for bit the single
passes' numbers on a block of several lanes' width with a remainder, and each sample's numbers do not depend on
where in the block it sits."""

import numpy as np
import pytest

from headneck import compiled
from headneck.io.case import parse_case
from headneck.model import load_model
from headneck.simulation import build_system
from headneck.simulation.tree_lanes import LANES


@pytest.fixture(scope="module")
def tree_and_g():
    case = parse_case('[impact]\nlocation = "AC"\ntype = "IVI"\n[simulation]\nt_end = 0.02\n')
    system = build_system(case, model=load_model("hyoid"))
    from headneck.simulation.tree_dynamics import RevoluteTree

    return RevoluteTree.of(system.model.pin_model), np.asarray(system.model.G, float)


@pytest.mark.skipif(not compiled.enabled(), reason="the lanes are the compiled kernel's")
def test_lanes_equal_single_passes_bit_for_bit(tree_and_g):
    tree, g = tree_and_g
    n = 2 * LANES + 7  # two whole lanes' widths and a remainder
    rng = np.random.default_rng(18)
    th = rng.uniform(-0.6, 0.6, size=(n, tree.nv))
    thd, field = rng.uniform(-5.0, 5.0, size=(n, tree.nv)), rng.normal(0.0, 10.0, size=(n, 3))
    joint = rng.integers(0, tree.nj, size=5)
    keep = np.array([tree.nj - 1, 3, 1, 0])
    r_local, p_local = np.linalg.qr(rng.normal(size=(5, 3, 3)))[0], rng.normal(0.0, 0.1, size=(5, 3))
    got = tree.passes(th, thd, field, g, False, joint, r_local, p_local, keep)
    kin = tree.kinematics(th)
    tau, wrench, acc, vel = tree.rnea(*kin, thd, np.zeros_like(thd), field)
    single = (kin[2], tree.reduced_mass_matrix(*kin, g), tau, vel[:, joint], kin[0][:, keep], kin[1][:, keep],
              wrench[:, keep], acc[:, keep], vel[:, keep], *tree.frames(kin[0], kin[1], joint, r_local, p_local))
    for a, b in zip(got[:1] + got[3:], single):
        assert a.tobytes() == b.tobytes()
    assert not np.any(got[2])
    # the samples in another position of the lanes: the same bytes
    part = tree.passes(th[LANES + 3:], thd[LANES + 3:], field[LANES + 3:], g, False, joint, r_local, p_local, keep)
    for a, b in zip(part, got):
        assert a.tobytes() == b[LANES + 3:].tobytes()


def _states(tree, n, seed):
    """A generator and ``n`` random samples: joint angles [rad], rates [rad/s], fields [m/s²]; the frames' joints
    and the kept joints (skull, upper neck, lower neck, ground)."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-0.6, 0.6, size=(n, tree.nv))
    thd, field = rng.uniform(-5.0, 5.0, size=(n, tree.nv)), rng.normal(0.0, 10.0, size=(n, 3))
    return rng, th, thd, field, np.arange(1, tree.nj, 3, dtype=np.intp), np.array([tree.nj - 1, 4, 1, 0])


@pytest.mark.skipif(not compiled.enabled(), reason="the lanes are the compiled kernel's")
def test_response_lanes_are_independent_and_a_failed_solve_stays_in_its_lane(tree_and_g):
    """The response on lanes: a sample's signals do not depend on its position in the block (the same bytes
    alone), and a sample whose reduced mass matrix is not positive definite gets NaN accelerations and
    reactions while every other sample's bytes stay as they were."""
    tree, g = tree_and_g
    n = 2 * LANES + 5
    rng, th, thd, field, joint, keep = _states(tree, n, 19)
    jw, resp, ic_r, mr, _, _, *kept = tree.passes(th, thd, field, g, False, joint,
                                                  np.broadcast_to(np.eye(3), (len(joint), 3, 3)),
                                                  np.zeros((len(joint), 3)), keep)[:11]
    walls = (rng.normal(0.0, 50.0, size=(n, len(joint), 6)),)
    tau0 = rng.normal(0.0, 5.0, size=(n, tree.nv))
    rest = (field, rng.normal(0.0, 10.0, size=(n, 3)), (rng.uniform(size=(2, len(joint))) > 0.5).astype(float),
            np.eye(3), np.zeros(3), np.full(3, 0.01))

    def signals(rows, mass=mr):
        return tree.response_signals(jw[rows], joint, tuple(w[rows] for w in walls), tau0[rows], mass[rows], g, keep,
                                     resp[rows], False, ic_r[rows], *(k[rows] for k in kept), *(r[rows] for r in rest[:2]),
                                     *rest[2:])

    whole = signals(slice(None))
    assert np.all(np.isfinite(whole))
    for rows in (slice(LANES + 3, None), slice(7, 8)):
        assert signals(rows).tobytes() == whole[rows].tobytes()
    bad = mr.copy()
    bad[LANES + 1] = -np.eye(g.shape[1])
    got = signals(slice(None), bad)
    others = np.arange(n) != LANES + 1
    assert got[others].tobytes() == whole[others].tobytes()
    assert np.all(np.isnan(got[LANES + 1, 12:24]))


@pytest.mark.skipif(not compiled.enabled(), reason="the lanes are the compiled kernels'")
def test_lanes_equal_the_one_sample_reference_kernels_byte_for_byte(tree_and_g, monkeypatch):
    """Every array of the passes (the response maps and G^T M G included) and the response's signals (its Cholesky
    factor and solves on the lanes) equal the kernels that run the samples one at a time
    (tree_kernels.passes_samples_kernel, tree_response_kernels.response_samples_kernel: the coordinates' code before
    the lanes), on two lanes' widths and a remainder; a 1-ulp change in a lane's arithmetic fails it."""
    from headneck.simulation import tree_dynamics, tree_kernels, tree_response_kernels

    tree, g = tree_and_g
    n = 2 * LANES + 9
    rng, th, thd, field, joint, keep = _states(tree, n, 20)
    r_local, p_local = np.linalg.qr(rng.normal(size=(len(joint), 3, 3)))[0], rng.normal(0.0, 0.1, size=(len(joint), 3))
    walls = (rng.normal(0.0, 50.0, size=(n, len(joint), 6)), rng.normal(0.0, 5.0, size=(n, len(joint), 6)))
    tau0 = rng.normal(0.0, 5.0, size=(n, tree.nv))
    rest = (field, rng.normal(0.0, 10.0, size=(n, 3)), (rng.uniform(size=(2, len(joint))) > 0.5).astype(float),
            np.eye(3), np.zeros(3), np.full(3, 0.01))

    def run():
        jw, resp, ic_r, mr, tau, twist, *kept = tree.passes(th, thd, field, g, False, joint, r_local, p_local, keep)
        sig = tree.response_signals(jw, joint, walls, tau0 + tau, mr, g, keep, resp, False, ic_r, *kept[:5], *rest)
        return (jw, resp, mr, tau, twist, *kept), sig

    lanes = run()
    cls = tree_dynamics.RevoluteTree
    monkeypatch.setattr(cls, "passes_kernel", property(lambda self: self._kernel(tree_kernels.passes_samples_kernel)))
    monkeypatch.setattr(cls, "response_signals_kernel",
                        property(lambda self: self._kernel(tree_response_kernels.response_samples_kernel)))
    samples = run()
    assert len(lanes[0]) == 12
    for k, (a, b) in enumerate(zip(lanes[0], samples[0])):
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), k
    assert np.all(np.isfinite(lanes[1])) and lanes[1].tobytes() == samples[1].tobytes()
