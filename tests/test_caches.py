"""The state kept from one call to the next is documented caches only, and each is invalidated when
what it was computed from changes:

- ``HeadNeckSystem`` keeps the last right-hand side's snapshot, q̈ and M_r for a Jacobian at the same
  (t, x); another state, another time, or a snapshot taken in between must not reuse it;
- ``Muscles.loads`` depends on its arguments only, not on the previous call (it used to reuse the
  evaluation of the last ``__call__`` at the same snapshot object, whatever the state);
- ``Muscles`` keeps index tables of the model's structure for the block outputs
  (constant for a model: the same outputs on a second, different block);
- the muscle sets and fiber equilibria a sweep worker reuses (``headneck.simulation.run``) are kept per
  thread: threads of a threaded Dask worker filling and evicting at once neither fail nor mix results;
- a system's set-up checks its placement views against Pinocchio's accessors once per layout and process,
  and computes the path segments' joint runs once per set of arguments (``headneck.dynamics.snapshot``,
  ``headneck.dynamics.fused.relative_columns``): a later system's views read its own Data, its runs are
  those computed afresh, in arrays of its own;
- the compiled plan (``FusedForces.bind``) borrows its arrays' memory: it is bound once, and the plan object keeps
  the arrays (and Pinocchio's Data its views alias) alive, so a reduced run's calls that hold the plan give the
  right numbers after the system that made them is gone.
"""

import gc
import sys
import threading
import weakref

import numpy as np
import pytest

from headneck.io.case import parse_case
from headneck.model import load_model
from headneck.simulation import build_system, initial_state
from headneck.simulation.outputs import derived_outputs


@pytest.fixture(scope="module")
def system_and_states():
    case = parse_case('[muscles]\nexcitation = 0.2\n[impact]\nlocation = "AE"\ntype = "IVI"\n'
                      '[simulation]\nt_end = 0.02\n')
    system = build_system(case, model=load_model("hyoid"))
    x0 = initial_state(system, case)
    rng = np.random.default_rng(3)
    xs = []
    for _ in range(3):
        x = x0.copy()
        x[:system.nq] += rng.uniform(-0.3, 0.3, system.nq)
        x[system.nq:2 * system.nq] = rng.normal(scale=3.0, size=system.nq)
        xs.append(x)
    return system, xs


def _case_and_system():
    case = parse_case('[muscles]\nexcitation = 0.2\n[impact]\nlocation = "AE"\ntype = "IVI"\n'
                      '[simulation]\nt_end = 0.02\n')
    return case, build_system(case, model=load_model("hyoid"))


def test_the_compiled_plan_is_bound_once(system_and_states):
    """A second bind would give the object new buffers while its first plan (held by a reduced run's calls) still
    reads the old ones, whose memory it borrows: refused with a clear error, the plan unchanged."""
    system, _ = system_and_states
    fused = system._fused
    plan = fused.plan
    assert plan is not None
    with pytest.raises(RuntimeError, match="bound already"):
        fused.bind(view=None, frames=None, moving=None, rot=None, org=None, jw=None, support=None, jac=None,
                   ancestor=None, G=None, M=None, c=None, dtau_dq=None, dtau_dv=None, n_states=None, theta0=None)
    assert fused.plan is plan


def test_a_reduced_runs_calls_outlive_the_system_that_made_them():
    """FusedForces.kept_rhs's state() and run(u) hold the plan, not the FusedForces object: after the system and its
    FusedForces are dropped and collected, and another system is built (reusing freed memory), they give the same bits
    as before (the plan keeps the arrays it borrows and Pinocchio's Data, whose M and nle it reads)."""
    case, system = _case_and_system()
    assert system._direct
    x = initial_state(system, case)
    x[:system.nq] += np.random.default_rng(4).uniform(-0.3, 0.3, system.nq)
    sl = system.slice_of(system.muscles)
    keep = np.r_[0:2 * system.nq, sl.start + system.muscles.n:system.n_states]
    t, k = 0.004, keep.size
    expected = system.kept_rhs(keep, x)(t, x[keep]).copy()  # the point forces and Pinocchio's Data at (t, x)
    fused = system._fused
    u = np.array(fused.m_term.inputs(t), dtype=float)
    calls = fused.kept_rhs(keep, x)
    xr, state, run, xr_dot = calls[0], calls[1], calls[2], calls[5]  # not claim(), which holds the object
    del calls

    def again():
        xr[:k] = x[keep]
        state()
        ok, _ = run(u)
        assert ok
        return xr_dot[:k].copy()

    assert again().tobytes() == expected.tobytes()
    gone = weakref.ref(fused)
    del system, fused
    gc.collect()
    assert gone() is None  # only the calls hold the plan now
    _, later = _case_and_system()  # new buffers and Data of the same sizes, where the freed ones were
    later.rhs(t, initial_state(later, case))
    litter = [np.full(n, np.nan) for n in range(1, 4000, 3)]
    assert again().tobytes() == expected.tobytes()
    del litter


def test_the_jacobian_reuses_the_last_rhs_only_at_the_same_point(system_and_states):
    system, (xa, xb, _) = system_and_states
    t = 0.004
    fresh = system.jacobian(t, xa).copy()  # no rhs before: computed from scratch
    system.rhs(t, xb)
    np.testing.assert_array_equal(system.jacobian(t, xa), fresh)  # another state: not reused
    system.rhs(t + 1e-3, xa)
    np.testing.assert_array_equal(system.jacobian(t, xa), fresh)  # another time: not reused
    system.rhs(t, xa)
    system.snapshot(t, xb)  # the kinematics buffers now hold another state
    np.testing.assert_array_equal(system.jacobian(t, xa), fresh)
    system.rhs(t, xa)
    np.testing.assert_allclose(system.jacobian(t, xa), fresh, rtol=0, atol=1e-12 * np.abs(fresh).max())  # reused


def test_the_jacobian_reads_the_rhs_muscle_evaluation_to_the_bit(system_and_states):
    """Right after the compiled right-hand side at a point, the compiled Jacobian forms the muscles' derivative rows
    from that call's evaluation block and work arrays (``fresh``) instead of evaluating the muscles again: the same
    Jacobian to the bit as with the evaluation redone (``fresh`` False), at several states and times."""
    system, xs = system_and_states
    fused = system._fused
    if fused is None or not (system._direct and fused.jacobian_ready):
        pytest.skip("the compiled direct Jacobian: numba is not installed or HEADNECK_NO_NUMBA is set")
    pin = pytest.importorskip("pinocchio")
    nq, n = system.nq, system.n_states
    for t in (0.001, 0.004, 0.009):
        for x in xs:
            u = fused.excitation(t)
            system._rhs_direct(t, x, u)
            pin.computeRNEADerivatives(system._fused_field_model(t), system._data0, system._last_rhs[6], fused.thd,
                                       system._G.dot(fused.xdot[nq:2 * nq]))
            reused = fused.jacobian(t, x, fused.thd, u, fused.mr, np.empty((n, n)), False, True).copy()
            again = fused.jacobian(t, x, fused.thd, u, fused.mr, np.empty((n, n)), False, False)
            np.testing.assert_array_equal(reused, again)


def test_muscle_loads_depend_on_their_arguments_only(system_and_states):
    system, (xa, xb, _) = system_and_states
    mus = system.muscles
    sl = system.slice_of(mus)
    snap = system.snapshot(0.0, xa)
    alone = mus.loads(snap, xa[sl])[0].copy()
    other = xa.copy()
    other[sl.start + mus.n:sl.stop] *= 0.97  # other fiber lengths (compliant tendons), the same snapshot object
    mus(snap, other[sl])
    np.testing.assert_array_equal(mus.loads(snap, xa[sl])[0], alone)
    assert np.abs(mus.loads(snap, other[sl])[0] - alone).max() > 1.0  # the state matters


def test_block_tables_are_the_model_structure_only(system_and_states):
    """The contributors' block outputs of a second block equal those of a fresh system."""
    system, xs = system_and_states
    x = np.array(xs)
    t = np.array([0.001, 0.002, 0.003])
    derived_outputs(system, t[:2], x[:2])  # builds the tables on one block
    again = derived_outputs(system, t, x)
    fresh_system = build_system(parse_case('[muscles]\nexcitation = 0.2\n[impact]\nlocation = "AE"\ntype = "IVI"\n'
                                           '[simulation]\nt_end = 0.02\n'), model=system.model)
    fresh = derived_outputs(fresh_system, t, x)
    for key in ("/muscles/tendon_force", "/neck/upper_moment", "/neck/lower_force"):
        np.testing.assert_array_equal(again[key][0], fresh[key][0], err_msg=key)


class _Halves:
    """A stand-in muscle set whose equilibrium is l_MT / 2 (the cache, not the muscles, is under test)."""

    def equilibrium_fiber_length(self, lmt, a0):
        return lmt / 2


def _in_8_threads(hammer):
    """``hammer(t)`` in 8 threads ``t`` at once, switching threads as often as possible."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=hammer, args=(t,)) for t in range(8)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    finally:
        sys.setswitchinterval(interval)


def test_the_reused_equilibria_are_safe_in_threads():
    from headneck.simulation import run

    mset, errors = _Halves(), []

    def hammer(t):
        try:
            for i in range(10000):  # 8 entries kept: nearly every call evicts one
                lmt = np.array([t, i], dtype=float)
                lm = run._equilibrium_fiber_length(mset, lmt, np.zeros(2))
                assert (lm == lmt / 2).all()
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(repr(exc))

    _in_8_threads(hammer)
    assert errors == []


def test_a_later_systems_views_and_path_runs_equal_a_fresh_computation():
    import pinocchio as pin

    from headneck.dynamics import fused, snapshot

    pm = load_model("hyoid").pin_model
    datas = [pm.createData() for _ in range(3)]
    views = [(snapshot.frame_placement_view(pm, d), snapshot.joint_placement_view(pm, d)) for d in datas]
    assert {layout[0] for layout in snapshot._CHECKED_LAYOUTS} >= {pin.framesForwardKinematics, pin.forwardKinematics}
    for d, (frames, joints) in zip(datas, views):  # each at its own configuration: each view reads its own Data
        pin.framesForwardKinematics(pm, d, pin.randomConfiguration(pm, -np.ones(pm.nq), np.ones(pm.nq)))
        for view, placements in ((frames, d.oMf), (joints, d.oMi)):
            assert view is not None
            for k, p in enumerate(placements):
                assert np.array_equal(view[k, :9].reshape(3, 3).T, p.rotation)
                assert np.array_equal(view[k, 9:], p.translation)
    rng = np.random.default_rng(11)
    support = (rng.random((5, 9)) < 0.5).astype(float)
    point_body = rng.integers(0, 5, 12)
    seg_from, seg_to = rng.integers(0, 12, 10), rng.integers(0, 12, 10)
    seg_muscle = np.sort(rng.integers(0, 4, 10))
    fresh = fused._relative_columns(support, point_body, seg_from, seg_to, seg_muscle, 4)
    first = fused.relative_columns(support, point_body, seg_from, seg_to, seg_muscle, 4)
    for a in first:
        a[...] = 7  # a caller's own arrays: the next call is not changed
    second = fused.relative_columns(support, point_body, seg_from, seg_to, seg_muscle, 4)
    assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(second, fresh))
    support[0] = 1.0 - support[0]  # other arguments: computed for them
    other = fused.relative_columns(support, point_body, seg_from, seg_to, seg_muscle, 4)
    assert all(np.array_equal(a, b) for a, b in zip(other, fused._relative_columns(support, point_body, seg_from,
                                                                                   seg_to, seg_muscle, 4)))


def test_the_path_runs_cache_is_safe_in_threads():
    """More than the 8 kept argument sets from 8 threads at once (a threaded Dask worker building systems): no
    KeyError from two threads evicting the same oldest entry, and each result its own arguments' runs."""
    from headneck.dynamics import fused

    rng = np.random.default_rng(5)
    cases = []
    for _ in range(24):
        args = ((rng.random((3, 4)) < 0.5).astype(float), rng.integers(0, 3, 6), rng.integers(0, 6, 5),
                rng.integers(0, 6, 5), np.sort(rng.integers(0, 2, 5)), 2)
        cases.append((args, fused._relative_columns(*args)))
    errors = []

    def hammer(t):
        try:
            for i in range(1500):
                args, want = cases[(7 * t + i) % len(cases)]
                got = fused.relative_columns(*args)
                assert all(np.array_equal(a, b) for a, b in zip(got, want))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(repr(exc))

    _in_8_threads(hammer)
    assert errors == [] and len(fused._RUNS) <= 8
