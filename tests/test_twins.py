"""Every compiled kernel agrees with its numpy twin: one parametrized test over the registry
:data:`headneck.compiled.TWINS` (values and, where the pair has them, partial derivatives, on random
states of the HYOID model), and the registry is complete (every kernel the gate dispatches and every
compiled muscle function is in it). The CasADi model's twins are checked in tests/test_fitting.py's
process (CasADi and OpenSim cannot share one)."""

import dataclasses

import numpy as np
import pytest

from headneck.compiled import TWINS, enabled
from headneck.dynamics import kernels
from headneck.dynamics.partials import LinePaths, fixed_force_stiffness, fixed_force_stiffness_numpy
from headneck.dynamics.snapshot import (BlockKinematics, body_jacobians_numpy, body_placements_numpy,
                                       frame_placements_numpy)
from headneck.forces.bushings import Bushings
from headneck.io.case import parse_case
from headneck.model import load_model
from headneck.muscles import MuscleSet, muscles_from_records
from headneck.muscles import _numba
from headneck.simulation import build_system, initial_state

pytestmark = pytest.mark.skipif(not enabled(), reason="numba is not installed or HEADNECK_NO_NUMBA is set")

N_STATES = 6


@pytest.fixture(scope="module")
def coupled():
    case = parse_case('[muscles]\nexcitation = 0.2\n[impact]\nlocation = "ALE"\ntype = "IVI"\n'
                      '[simulation]\nt_end = 0.02\n')
    system = build_system(case, model=load_model("hyoid"))
    return system, initial_state(system, case)


def _states(system, x0, seed):
    """Random poses (±0.5 rad), rates (5 rad/s) and muscle states around the initial ones."""
    rng = np.random.default_rng(seed)
    mus = system.muscles
    sl = system.slice_of(mus)
    for _ in range(N_STATES):
        x = x0.copy()
        x[:system.nq] += rng.uniform(-0.5, 0.5, system.nq)
        x[system.nq:2 * system.nq] = rng.normal(scale=5.0, size=system.nq)
        x[sl.start:sl.start + mus.n] = rng.uniform(0.02, 0.9, mus.n)
        if mus.compliant:
            x[sl.start + mus.n:sl.stop] *= rng.uniform(0.9, 1.1, mus.n)
        yield rng, x


def _close(a, b, rtol, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.abs(b).max()) if b.size else 0.0
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * max(scale, 1e-300), err_msg=what)


def _body_jacobians(coupled):
    system, x0 = coupled
    for _, x in _states(system, x0, 1):
        snap = system.snapshot(0.0, x)
        jac = np.empty_like(snap.jac)
        kernels.body_jacobians(snap.jac_world, snap.org, system.support, jac)
        _close(jac, body_jacobians_numpy(snap.jac_world, snap.org, system.support), 1e-14, "jac")


def _body_placements(coupled):
    """The compiled placements and Jacobians from the 4 × 4 reads of each body's frame (the snapshot's path when
    the frame placements are not one array) against the numpy twin on the same reads and the snapshot's."""
    system, x0 = coupled
    moving = system._moving
    for _, x in _states(system, x0, 19):
        snap = system.snapshot(0.0, x)
        hom = np.array([system._data.oMf[f].homogeneous for f in system._moving_frames])
        out = [np.full_like(snap.rot, np.nan), np.full_like(snap.org, np.nan), np.empty_like(snap.jac)]
        ref = [np.full_like(snap.rot, np.nan), np.full_like(snap.org, np.nan), np.empty_like(snap.jac)]
        for rot, org, jac in (out, ref):
            rot[:], org[:] = system._rot, system._org
            rot[moving], org[moving] = np.nan, np.nan  # each must write every moving body
        kernels.body_placements(hom, moving, out[0], out[1], snap.jac_world, system.support, out[2])
        body_placements_numpy(hom, moving, ref[0], ref[1], snap.jac_world, system.support, ref[2])
        for a, b, what in zip(out, ref, ("rot", "org", "jac")):
            _close(a, b, 0.0 if what != "jac" else 1e-14, what)
        _close(snap.rot, ref[0], 0.0, "rot, snapshot")
        _close(snap.org, ref[1], 0.0, "org, snapshot")


def _path_geometry(coupled):
    system, x0 = coupled
    mus = system.muscles
    for _, x in _states(system, x0, 2):
        snap = system.snapshot(0.0, x)
        got = [a.copy() for a in mus.path(snap)]
        for a, b, what in zip(got, mus.path_numpy(snap), ("length", "speed", "dl/dtheta")):
            _close(a, b, 1e-13, what)


def _bushing_torques(coupled):
    system, x0 = coupled
    bus = next(c for c in system.contributors if isinstance(c, Bushings))
    for _, x in _states(system, x0, 3):
        snap = system.snapshot(0.0, x)
        _close(bus(snap, None)[0].copy(), bus.torques_numpy(snap)[0], 1e-12, "bushing torques")


def _frame_placements(coupled):
    """The snapshot's placements read through the array over Pinocchio's frame placements (compiled and numpy)
    against Pinocchio's own per-frame accessors, and the compiled read against the numpy one."""
    system, x0 = coupled
    view = system._frame_view
    assert view is not None  # this Pinocchio stores the placements as one array
    frames, moving = system._moving_frame_rows, system._moving
    for _, x in _states(system, x0, 29):
        snap = system.snapshot(0.0, x)  # compiled, through the view
        for b, f in zip(moving, frames):
            _close(snap.rot[b], system._data.oMf[int(f)].rotation, 0.0, "rotation")
            _close(snap.org[b], system._data.oMf[int(f)].translation, 0.0, "origin")
        rot, org, jac = np.full_like(snap.rot, np.nan), np.full_like(snap.org, np.nan), np.empty_like(snap.jac)
        rot[:], org[:] = system._rot, system._org
        rot[moving], org[moving] = np.nan, np.nan
        frame_placements_numpy(view, frames, moving, rot, org, snap.jac_world, system.support, jac)
        _close(snap.rot, rot, 0.0, "rot")
        _close(snap.org, org, 0.0, "org")
        _close(snap.jac, jac, 1e-14, "jac")


def _bushing_partials(coupled):
    system, x0 = coupled
    bus = next(c for c in system.contributors if isinstance(c, Bushings))
    for _, x in _states(system, x0, 4):
        snap = system.snapshot(0.0, x)
        p, ref = bus.partials(snap, None), bus.partials_numpy(snap)
        _close(p.tau_theta, ref.tau_theta, 1e-11, "d tau / d theta")
        _close(p.tau_theta_dot, ref.tau_theta_dot, 1e-11, "d tau / d theta_dot")


def _muscle_forces(coupled):
    """The fused call (path + set + Eq. 3 + joint torques) against the separate calls."""
    system, x0 = coupled
    mus = system.muscles
    sl = system.slice_of(mus)
    assert mus._fused
    for _, x in _states(system, x0, 5):
        snap = system.snapshot(0.0, x)
        tau, xdot = (np.array(v) for v in mus(snap, x[sl]))
        n = mus.n
        lmt, vmt, dl = mus.path_numpy(snap)
        ev = mus.set.evaluate(lmt, vmt, x[sl][:n], x[sl][n:])
        adot, _ = mus.set.activation_rate(mus.excitation(0.0), x[sl][:n])
        _close(tau, -dl.T @ ev.tendon_force, 1e-12, "tau")
        _close(xdot, np.concatenate([adot, ev.fiber_velocity]), 1e-12, "state derivative")


def _line_partials(coupled):
    system, x0 = coupled
    m = system.model
    paths = LinePaths(m.point_body, m.point_local, m.segment_from, m.segment_to, m.segment_muscle, m.n_muscles)
    for rng, x in _states(system, x0, 6):
        snap = system.snapshot(0.0, x)
        w = rng.uniform(0.0, 300.0, m.n_muscles)
        dl, hess = paths._weighted_hessian_compiled(snap, w)
        geo = paths.geometry(snap)
        _close(dl, geo.dl, 1e-13, "dl/dtheta")
        _close(hess, paths.weighted_hessian(snap, geo, w), 1e-11, "weighted Hessian")


def _point_stiffness(coupled):
    system, x0 = coupled
    nb = len(system.model.body_names)
    for rng, x in _states(system, x0, 7):
        snap = system.snapshot(0.0, x)
        k = int(rng.integers(1, 40))
        bodies, pts, f = rng.integers(0, nb, k), rng.normal(scale=0.1, size=(k, 3)), rng.normal(scale=100.0, size=(k, 3))
        _close(fixed_force_stiffness(snap, bodies, pts, f), fixed_force_stiffness_numpy(snap, bodies, pts, f),
               1e-12, "fixed-force stiffness")


def _muscle_block(coupled):
    """The muscles' block outputs, compiled against the numpy block (tendon force, fiber length, wrenches).
    The samples in order: random states, each followed by a copy with its fiber lengths moved by up to
    1e-4 relative (the compiled kernel starts a tendon root from the previous sample's) and by one with
    them 8 % shorter (tendons stretched past the tendon curve's Bézier domain: its linear extension); the
    block covers slack tendons, the curve and beyond it."""
    system, x0 = coupled
    mus = system.muscles
    sl = system.slice_of(mus)
    rng = np.random.default_rng(81)
    xs = []
    for _, x in _states(system, x0, 8):
        near, short = x.copy(), x.copy()
        near[sl.start + mus.n:sl.stop] *= 1.0 + rng.uniform(-1e-4, 1e-4, mus.n)
        short[sl.start + mus.n:sl.stop] *= 0.92
        xs += [x, near, short]
    ft = _check_muscle_block(system, np.array(xs))
    tables = mus.set.compiled_tables()
    y_end = tables[4][2 * mus.n:3 * mus.n, 3]  # the tendon curves' value at the end of their Bézier domain
    norm = ft / mus.set.max_isometric_force
    assert np.any(norm == 0.0) and np.any((norm > 0.0) & (norm < y_end)) and np.any(norm > y_end)
    # the rigid-tendon kernel (muscle_block_rigid) on the same poses and rates
    case = parse_case('[model]\ntendon = "rigid"\n[muscles]\nexcitation = 0.2\n[impact]\nlocation = "ALE"\n'
                      'type = "IVI"\n[simulation]\nt_end = 0.02\n')
    rigid = build_system(case, model=load_model("hyoid"))
    assert not rigid.muscles.compliant
    xr = np.array([x[:rigid.n_states] for x in xs])
    ft_rigid = _check_muscle_block(rigid, xr)
    assert np.any(ft_rigid > 0.0)


def _check_muscle_block(system, xs):
    """The compiled muscle block of ``system`` at the states ``xs`` against its numpy twin; its tendon forces."""
    mus = system.muscles
    sl = system.slice_of(mus)
    snaps = [system.snapshot(0.0, x) for x in xs]
    one = [BlockKinematics.of_snapshot(s, x) for s, x in zip(snaps, xs)]
    block = BlockKinematics(system.support, t=np.zeros(len(xs)), x=xs, q=xs[:, :system.nq],
                            qd=xs[:, system.nq:2 * system.nq], th=np.array([b.th[0] for b in one]),
                            thd=np.array([b.thd[0] for b in one]), rot=np.array([b.rot[0] for b in one]),
                            org=np.array([b.org[0] for b in one]), jw=np.array([b.jw[0] for b in one]),
                            twist=np.array([b.twist[0] for b in one]))
    got = mus.block_loads(block, xs[:, sl])
    act, lm, ft, lmt, w = mus.block_numpy(block, xs[:, sl])
    _close(got.datasets["/muscles/tendon_force"][0], ft, 1e-12, "tendon force")
    _close(got.datasets["/muscles/fiber_length"][0], lm, 1e-12, "fiber length")
    _close(got.datasets["/muscles/mtu_length"][0], lmt, 1e-13, "MTU length")
    _close(got.body_wrenches, w, 1e-11, "body wrenches")
    lmt_got = got.datasets["/muscles/mtu_length"][0]  # the kernel's strains: mtu_strain's of its lengths, bit for bit
    np.testing.assert_array_equal(got.datasets["/muscles/mtu_strain"][0], mus.set.mtu_strain(lmt_got))
    return ft


@pytest.fixture(scope="module")
def muscle_pair():
    """(compiled, numpy-only) sets of the HYOID muscles, fiber damping mixed so both velocity solves run."""
    recs = load_model("hyoid").muscle_records
    muscles = [dataclasses.replace(m, fiber_damping=0.1 if i % 3 else 0.0) for i, m in enumerate(muscles_from_records(recs))]
    fast = MuscleSet(muscles)
    slow = MuscleSet(muscles, compiled=False)  # the numpy path only (what HEADNECK_NO_NUMBA gives)
    return fast, slow


def _muscle_states(ms, rng):
    lo, lts = ms.optimal_fiber_length, ms.tendon_slack_length
    lm = lo * rng.uniform(0.3, 1.8, ms.n)
    lmc = np.maximum(lm, ms.minimum_fiber_length)
    cos = np.sqrt(1.0 - np.minimum(ms.parallelogram_height / lmc, ms.sin_maximum_pennation_angle) ** 2)
    lmt = lmc * cos + lts * rng.uniform(0.97, 1.08, ms.n)
    vmt = rng.uniform(-1.0, 1.0, ms.n) * ms.velocity_scale * 0.5
    return lmt, vmt, rng.uniform(0.0, 1.0, ms.n), lm


def _evaluate_millard(muscle_pair):
    fast, slow = muscle_pair
    rng = np.random.default_rng(9)
    fields = [f.name for f in dataclasses.fields(type(slow.evaluate(*_muscle_states(slow, rng))))]
    for _ in range(N_STATES):
        state = _muscle_states(fast, rng)
        a, b = fast.evaluate(*state, derivatives=True), slow.evaluate(*state, derivatives=True)
        for name in fields:  # values and every partial derivative
            x, y = getattr(a, name), getattr(b, name)
            if y is None or np.asarray(y).dtype == bool:
                np.testing.assert_array_equal(x, y, err_msg=name)
            else:
                _close(x, y, 1e-12, name)


def _tendon_force_millard(muscle_pair):
    fast, slow = muscle_pair
    rng = np.random.default_rng(10)
    compliant, undamped, coef, breaks, ends, index, params = fast.compiled_tables()
    assert compliant
    for _ in range(N_STATES):
        lmt, vmt, a, lm = _muscle_states(fast, rng)
        ft, lm_out = np.empty(fast.n), np.empty(fast.n)
        _numba.tendon_force_millard(lmt, lm, coef, breaks, ends, index, params, ft, lm_out)
        ev = slow.evaluate(lmt, vmt, a, lm)
        _close(ft, ev.tendon_force, 1e-12, "tendon force")
        _close(lm_out, ev.fiber_length, 1e-14, "fiber length")


def _activation_rate(muscle_pair):
    fast, slow = muscle_pair
    rng = np.random.default_rng(11)
    for _ in range(N_STATES):
        u, a = rng.uniform(0.0, 1.0, fast.n), rng.uniform(-0.05, 1.05, fast.n)
        for x, y, what in zip(fast.activation_rate(u, a), slow.backend._activation_rate_numpy(u, a), ("da/dt", "d(da/dt)/da")):
            _close(x, y, 1e-14, what)


def _bushing_block(coupled):
    """The bushings' block kernel (outputs) against :func:`headneck.forces.bushings.bushing_moment` and
    :func:`headneck.forces.bushings.wall_numpy`: the moments to rounding, the body wrenches the numpy product of
    the kernel's own moments bit for bit."""
    from headneck.forces import bushings

    system, x0 = coupled
    bus = next(c for c in system.contributors if isinstance(c, Bushings))
    kernel = bushings.block_kernel()
    assert kernel is not None
    rng = np.random.default_rng(14)
    nb = len(system.model.body_names)
    rot = np.linalg.qr(rng.normal(size=(N_STATES, nb, 3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))[..., None, None]  # proper rotations
    twist = rng.normal(0.0, 5.0, size=(N_STATES, nb, 6))
    cos_b, w = np.empty((N_STATES, len(bus.b1))), np.full((N_STATES, nb, 6), np.nan)  # every entry written
    kernel(rot, twist, bus.b1, bus.b2, bus.k, bus.d, cos_b, w)
    qb, _, m_ref = bushings.bushing_moment(rot[:, bus.b1], rot[:, bus.b2], twist[:, bus.b2, 3:] - twist[:, bus.b1, 3:],
                                           bus.k, bus.d)
    w_ref = bushings.wall_numpy(m_ref, bus.b1, bus.b2, nb)
    _close(w, w_ref, 1e-13, "bushing body wrenches")
    _close(cos_b, np.cos(qb[..., 1]), 1e-14, "cos of the middle angle")
    # the same law per bushing as the right-hand side's (bushing_moment_core): its moments, summed on the
    # bodies by the numpy product, give the kernel's wrenches bit for bit
    from headneck.dynamics import _compiled_bushing

    m, cos_m = np.empty((N_STATES, len(bus.b1), 3)), np.empty((N_STATES, len(bus.b1)))
    for s in range(N_STATES):
        for i, (p, q) in enumerate(zip(bus.b1, bus.b2)):
            w_rel = twist[s, q, 3:] - twist[s, p, 3:]
            cos_m[s, i], *m[s, i] = _compiled_bushing.bushing_moment_core(rot[s], p, q, *w_rel, bus.k, bus.d, i)
    np.testing.assert_array_equal(w, bushings.wall_numpy(m, bus.b1, bus.b2, nb))
    np.testing.assert_array_equal(cos_b, cos_m)


def _fused_forces(coupled):
    """The compiled force sum (muscles, bushings and the other contributors' rows in one call) against
    each contributor's own ``__call__`` summed in order: the same additions, so the same bits."""
    system, x0 = coupled
    assert system._fused is not None
    for _, x in _states(system, x0, 13):
        snap = system.snapshot(0.003, x)
        tau, xdots = system.generalized_forces(snap, x)
        ref_tau, ref_xdots = system.generalized_forces_generic(snap, x)
        np.testing.assert_array_equal(tau, ref_tau)
        np.testing.assert_array_equal(np.concatenate(xdots), np.concatenate(ref_xdots))


def _fused_rhs(coupled):
    """The compiled right-hand side (point force, ordered sum, gravity in nonLinearEffects, Cholesky solve)
    against the numpy one (each contributor's ``__call__``, LAPACK's solve): other additions, so equal
    to rounding; the kernel's point-force rows are checked with the impact on (t after its onset)."""
    system, x0 = coupled
    assert system._fused is not None and system._fused.points and system._fused.fields
    t = 0.003
    assert np.any(system._fused.points[0].inputs(t))
    for _, x in _states(system, x0, 17):
        ref = system.rhs_generic(t, x)
        _close(system.rhs(t, x), ref, 1e-12, "right-hand side")


def _fused_kept_rhs(coupled):
    """The compiled right-hand side on a reduced state (the embedding, joint angles and kept rows in the compiled
    calls) against the numpy one at the embedded state, cut to the kept rows (equal to rounding), and against the
    full compiled right-hand side (the same calls: the same bits); a second reduced run of the same system in
    between does not change the first one's frozen states."""
    system, x0 = coupled
    t = 0.003
    sl = system.slice_of(system.muscles)
    keep = np.r_[0:2 * system.nq, sl.start + system.muscles.n:system.n_states]  # the activations frozen
    for k, (_, x) in enumerate(_states(system, x0, 29)):
        kept = system.kept_rhs(keep, x)
        assert kept is not None
        if k % 2:  # another run claims the plan's buffers: the first one takes them back
            other = x.copy()
            other[sl.start:sl.start + system.muscles.n] = 0.5
            system.kept_rhs(keep, other)(t, other[keep])
        out = kept(t, x[keep])
        _close(out, system.rhs_generic(t, x)[keep], 1e-12, "reduced right-hand side")
        np.testing.assert_array_equal(out, system.rhs(t, x)[keep])


def _fused_jacobian(coupled):
    """The compiled Jacobian (the muscles', bushings' and point force's partials, gravity in the RNEA
    derivatives, the Cholesky solve) against each contributor's own ``partials`` and NumPy's solve: other
    additions, so equal to rounding; with the impact on, right after the right-hand side at the same point
    (its reuse) and at a fresh point."""
    system, x0 = coupled
    assert system._fused is not None and system._fused.jacobian_ready and system._fused_jacobian_ok
    t = 0.003
    for k, (_, x) in enumerate(_states(system, x0, 23)):
        if k % 2:
            system.rhs(t, x)
        jac = system.jacobian(t, x)
        _close(jac, system.jacobian_generic(t, x), 1e-12, "solver Jacobian")


def _tree_reduced_mass_matrix(coupled):
    tree, _, kin, *_ = _tree(coupled)
    g = coupled[0].model.G
    m = tree.reduced_mass_matrix(*kin, g)
    _close(m, tree.reduced_mass_matrix_numpy(*kin, g), 1e-14, "reduced mass matrix")
    assert m.shape[1] == g.shape[1] < g.shape[0]  # coupled: fewer coordinates than joints


def _tree_accelerated(coupled):
    tree, _, kin, thd, thdd, field = _tree(coupled)
    for a, b, what in zip(tree.accelerated(*kin, thdd), tree.accelerated_numpy(*kin, thdd),
                          ("transmitted wrenches", "accelerations")):
        _close(a, b, 1e-14, what)
    # with the pass at zero accelerations, the whole pass (its linearity)
    _, w0, a0, _ = tree.rnea(*kin, thd, np.zeros_like(thdd), field)
    _, w, a, _ = tree.rnea(*kin, thd, thdd, field)
    wa, aa = tree.accelerated(*kin, thdd)
    _close(w0 + wa, w, 1e-13, "linearity: wrenches")
    _close(a0 + aa, a, 1e-13, "linearity: accelerations")


def _neck_signals(coupled):
    """The outputs' head and neck signals, compiled against numpy, on random kinematics and wrenches."""
    from headneck.simulation import neck_signals

    system, _ = coupled
    kernel = neck_signals.signals_kernel()
    assert kernel is not None
    rng = np.random.default_rng(15)
    n, nb = N_STATES, len(system.model.body_names)

    def rotations():
        r = np.linalg.qr(rng.normal(size=(n, 3, 3)))[0]
        return r * np.sign(np.linalg.det(r))[:, None, None]

    args = (rotations(), *rng.normal(0.0, 0.1, size=(3, n, 3)), rotations(), *rng.normal(0.0, 50.0, size=(2, n, 6)),
            rng.normal(0.0, 100.0, size=(n, 6)), rng.normal(0.0, 5.0, size=(n, 6)),
            rng.normal(0.0, 20.0, size=(n, nb, 6)), rng.normal(0.0, 10.0, size=(n, 3)), rng.normal(0.0, 10.0, size=(n, 3)),
            (rng.uniform(size=(2, nb)) > 0.5).astype(float), rotations()[0], *rng.normal(0.0, 0.05, size=(2, 3)))
    out = np.empty((n, 28))
    kernel(*args, out)
    _close(out, neck_signals.signals_numpy(*args), 1e-13, "head and neck signals")


def _tree(coupled):
    """The outputs' block kinematics and dynamics of the all-revolute tree, each kernel and its numpy twin
    at random configurations, rates, accelerations and fields."""
    from headneck.simulation.tree_dynamics import RevoluteTree

    system, _ = coupled
    pm = system.model.pin_model
    tree = RevoluteTree.of(pm)
    assert None not in (tree.kernel, tree.frames_kernel, tree.mass_kernel, tree.rnea_kernel, tree.accelerated_kernel)
    rng = np.random.default_rng(12)
    th = rng.uniform(-0.6, 0.6, size=(N_STATES, pm.nq))
    thd, thdd = rng.uniform(-5.0, 5.0, size=(N_STATES, pm.nv)), rng.uniform(-500.0, 500.0, size=(N_STATES, pm.nv))
    field = rng.normal(0.0, 10.0, size=(N_STATES, 3))
    return tree, th, tree.kinematics(th), thd, thdd, field


def _tree_kinematics(coupled):
    tree, th, kin, *_ = _tree(coupled)
    for a, b, what in zip(kin, tree.numpy(th), ("rotations", "origins", "WORLD Jacobian")):
        _close(a, b, 1e-14, what)


def _tree_frames(coupled):
    tree, _, kin, *_ = _tree(coupled)
    rng = np.random.default_rng(13)
    joint = rng.integers(0, tree.nj, size=9)
    r_local = np.linalg.qr(rng.normal(size=(9, 3, 3)))[0]
    p_local = rng.normal(0.0, 0.1, size=(9, 3))
    for a, b, what in zip(tree.frames(kin[0], kin[1], joint, r_local, p_local),
                          tree.frames_numpy(kin[0], kin[1], joint, r_local, p_local), ("rotations", "origins")):
        _close(a, b, 1e-14, what)


def _tree_mass_matrix(coupled):
    tree, _, kin, *_ = _tree(coupled)
    m = tree.mass_matrix(*kin)
    _close(m, tree.mass_matrix_numpy(*kin), 1e-14, "mass matrix")
    assert np.allclose(m, np.swapaxes(m, 1, 2), rtol=0, atol=1e-15) and np.linalg.eigvalsh(m).min() > 0


def _tree_rnea(coupled):
    tree, _, kin, thd, thdd, field = _tree(coupled)
    for a, b, what in zip(tree.rnea(*kin, thd, thdd, field), tree.rnea_numpy(*kin, thd, thdd, field),
                          ("joint torques", "transmitted wrenches", "accelerations", "twists")):
        _close(a, b, 1e-14, what)


def _tree_passes(coupled):
    """The outputs' fused pass before the loads, compiled against its numpy twin, in the coordinates of the
    coupled model (Gᵀ M G) and in the joint angles (the full mass matrix), and against the single passes
    on the rows it keeps."""
    tree, th, kin, thd, _, field = _tree(coupled)
    system = coupled[0]
    rng = np.random.default_rng(14)
    joint = rng.integers(0, tree.nj, size=9)
    keep = np.array([tree.nj - 1, 3, 0, 7])
    r_local, p_local = np.linalg.qr(rng.normal(size=(9, 3, 3)))[0], rng.normal(0.0, 0.1, size=(9, 3))
    r_local[2], p_local[2] = np.eye(3), 0.0  # a frame on its joint's placement (copied, not multiplied)
    names = ("WORLD Jacobian", "response maps", "reaction composite inertias", "mass matrix", "joint torques",
             "frame twists", "rotations", "origins", "transmitted wrenches", "accelerations", "twists", "frame rotations",
             "frame origins")
    for g, full in ((system.model.G, False), (np.eye(tree.nv), True)):
        got = tree.passes(th, thd, field, g, full, joint, r_local, p_local, keep)
        for a, b, what in zip(got, tree.passes_numpy(th, thd, field, g, full, joint, r_local, p_local, keep), names):
            _close(a, b, 1e-13, what)
        mass = tree.mass_matrix(*kin) if full else tree.reduced_mass_matrix(*kin, g)
        tau, wrench, acc, vel = tree.rnea(*kin, thd, np.zeros_like(thd), field)
        single = (kin[2], mass, tau, vel[:, joint], kin[0][:, keep], kin[1][:, keep], wrench[:, keep], acc[:, keep],
                  vel[:, keep], *tree.frames(kin[0], kin[1], joint, r_local, p_local))
        for a, b, what in zip(got[:1] + got[3:], single, names[:1] + names[3:]):
            np.testing.assert_array_equal(a, b, err_msg=what)  # the same arithmetic as the single kernels
        # the maps: the accelerated pass' rows at random q̈ (its linearity), skull joint, and two reactions (in
        # the joint angles the reactions' own accelerations through their composite inertias besides)
        qdd = rng.normal(0.0, 300.0, size=(len(th), g.shape[1]))
        w_a, a_a = tree.accelerated(*kin, qdd @ np.asarray(g).T)
        lin = tree._response_linear(kin[2], got[1], full, got[2], keep, qdd)
        if not full:
            assert not np.any(got[2])
        _close(lin[:, 0], a_a[:, keep[0]], 1e-12, "maps: skull joint acceleration")
        _close(lin[:, 1:], w_a[:, keep[1:3]], 1e-12, "maps: transmitted wrenches")
        assert np.abs(lin[:, 1:]).max() > 1.0  # not vacuous


def _tree_response_signals(coupled):
    """The outputs' one call after the loads (the loads' generalized forces, the reduced solve, the
    accelerated pass and the head and neck signals), compiled against its numpy twin on random wrenches and
    torques, T1 on a joint and on the ground."""
    tree, th, _, thd, _, field = _tree(coupled)
    system = coupled[0]
    model = system.model
    g, joint = model.G, np.asarray(system.body_joint, dtype=np.intp)
    rng = np.random.default_rng(18)
    body_w = rng.normal(0.0, 50.0, size=(len(th), len(joint), 6))
    tau0 = rng.normal(0.0, 5.0, size=(len(th), tree.nv))
    skj = model.pin_model.frames[int(model.skull_frame_id)].parentJoint
    rest = (field, rng.normal(0.0, 10.0, size=(len(th), 3)), (rng.uniform(size=(2, len(joint))) > 0.5).astype(float),
            np.linalg.qr(rng.normal(size=(3, 3)))[0], *rng.normal(0.0, 0.05, size=(2, 3)))
    for t1, (gm, full) in ((model.pin_model.parents[model.lower_neck_joint], (g, False)), (0, (g, False)),
                           (0, (np.eye(tree.nv), True))):
        keep = np.array([skj, model.upper_neck_joint, model.lower_neck_joint, t1])
        jw, resp, ic_r, mr, _, _, *kept = tree.passes(th, thd, field, gm, full, joint,
                                                      np.broadcast_to(np.eye(3), (len(joint), 3, 3)),
                                                      np.zeros((len(joint), 3)), keep)[:11]
        # full C-contiguous walls, and a mix of a full one with one broadcast per body (a contributor's
        # block_loads may return either: the tuple must still be of one numba type)
        for walls in ((body_w, 0.5 * body_w[::-1]), (body_w, 0.5 * body_w[0])):
            args = (jw, joint, walls, tau0, mr, gm, keep, resp, full, ic_r, *kept, *rest)
            got = tree.response_signals(*args)
            _close(got, tree.response_signals_numpy(*args), 1e-12, "response and signals")
            assert np.abs(got[:, 12:24]).max() > 1.0  # not vacuous: the reactions carry the loads


def test_the_right_hand_side_runs_at_its_entry_point_with_the_dispatchers_bits(coupled, monkeypatch):
    """After its first call the compiled right-hand side runs at numba's native entry point (headneck.dynamics.fused):
    the same bits as the dispatcher; a read-only state goes to the dispatcher (another numba type), the same bits;
    an entry point that raises TypeError (another numba release's form) falls back to the dispatcher for good, in
    the full right-hand side and in the reduced one's two calls (FusedForces.kept_rhs)."""
    system, x0 = coupled
    fused = system._fused
    assert system._direct and fused is not None
    xs = [x for _, x in _states(system, x0, 41)][:3]
    system.rhs(0.003, xs[0])
    system.rhs(0.003, xs[0])
    entry = fused._rhs_entry
    assert entry is not None  # the entry path is taken from the second call on
    at_entry = [system.rhs(0.003, x) for x in xs]
    fused._rhs_entry = None  # the dispatcher (_u_seen is set: it stays there)
    through_dispatcher = [system.rhs(0.003, x) for x in xs]
    for a, b in zip(at_entry, through_dispatcher):
        assert a.tobytes() == b.tobytes()
    fused._rhs_entry = entry
    frozen = xs[1].copy()
    frozen.flags.writeable = False
    assert system.rhs(0.003, frozen).tobytes() == through_dispatcher[1].tobytes()
    calls = []

    def stale(*args):
        calls.append(1)
        raise TypeError("an entry point of another form")

    fused._rhs_entry = stale
    assert system.rhs(0.003, xs[2]).tobytes() == through_dispatcher[2].tobytes()
    assert calls == [1] and fused._rhs_entry is None
    fused._rhs_entry = entry
    from headneck.dynamics import fused as fused_module

    monkeypatch.setattr(fused_module, "_entry_point", lambda kernel, args: stale)  # both reduced calls' entries
    keep = np.arange(2 * system.nq)
    kept = system.kept_rhs(keep, xs[2])
    first = kept(0.003, xs[2][keep])  # the dispatchers; then the stale entries, each once; then the dispatchers
    assert all(kept(0.003, xs[2][keep]).tobytes() == first.tobytes() for _ in range(2)) and calls == [1, 1, 1]
    np.testing.assert_array_equal(first, through_dispatcher[2][keep])


def _cfc_biquad(_):
    """The CFC filter's second-order recursion compiled against its Python loop: the same numbers bit for
    bit (random data and start states, three columns), and the whole filter with and without it."""
    from headneck import compiled
    from headneck.metrics import cfc_filter, filters

    kernel = filters.biquad_kernel()
    assert kernel is not None
    rng = np.random.default_rng(17)
    x, zi = rng.normal(0.0, 100.0, size=(2001, 3)), rng.normal(0.0, 10.0, size=(2, 3))
    coef = (0.02, 0.04, 0.02, -1.6, 0.7)
    y = np.empty_like(x)
    kernel(*coef, x, zi, y)
    np.testing.assert_array_equal(y, filters._biquad_python(*coef, x, zi))
    signal = np.cumsum(rng.normal(size=(1501, 2)), axis=0)
    with compiled.numpy_twins():
        python = cfc_filter(signal, 10_000.0, 180)
    np.testing.assert_array_equal(cfc_filter(signal, 10_000.0, 180), python)


CHECKS = {
    "headneck.dynamics.kernels.body_jacobians": (_body_jacobians, "coupled"),
    "headneck.dynamics.kernels.body_placements": (_body_placements, "coupled"),
    "headneck.dynamics.kernels.path_geometry": (_path_geometry, "coupled"),
    "headneck.dynamics.kernels.bushing_torques": (_bushing_torques, "coupled"),
    "headneck.dynamics.kernels.bushing_partials": (_bushing_partials, "coupled"),
    "headneck.dynamics.kernels.muscle_forces": (_muscle_forces, "coupled"),
    "headneck.dynamics.kernels.line_partials": (_line_partials, "coupled"),
    "headneck.dynamics.kernels.point_stiffness": (_point_stiffness, "coupled"),
    "headneck.dynamics.kernels.muscle_block": (_muscle_block, "coupled"),
    "headneck.dynamics.kernels.fused_forces": (_fused_forces, "coupled"),
    "headneck.dynamics.kernels.fused_rhs": (_fused_rhs, "coupled"),
    "headneck.dynamics.kernels.frame_placements": (_frame_placements, "coupled"),
    "headneck.dynamics.kernels.fused_jacobian": (_fused_jacobian, "coupled"),
    "headneck.dynamics.kernels.fused_kept_rhs": (_fused_kept_rhs, "coupled"),
    "headneck.muscles._numba.evaluate_millard": (_evaluate_millard, "muscle_pair"),
    "headneck.muscles._numba.tendon_force_millard": (_tendon_force_millard, "muscle_pair"),
    "headneck.muscles._numba.activation_rate": (_activation_rate, "muscle_pair"),
    "headneck.forces.bushings.block_kernel": (_bushing_block, "coupled"),
    "headneck.simulation.neck_signals.signals_kernel": (_neck_signals, "coupled"),
    "headneck.simulation.tree_dynamics.kinematics_kernel": (_tree_kinematics, "coupled"),
    "headneck.simulation.tree_dynamics.frames_kernel": (_tree_frames, "coupled"),
    "headneck.simulation.tree_dynamics.mass_matrix_kernel": (_tree_mass_matrix, "coupled"),
    "headneck.simulation.tree_dynamics.rnea_kernel": (_tree_rnea, "coupled"),
    "headneck.simulation.tree_dynamics.accelerated_kernel": (_tree_accelerated, "coupled"),
    "headneck.simulation.tree_dynamics.reduced_mass_matrix_kernel": (_tree_reduced_mass_matrix, "coupled"),
    "headneck.metrics.filters.biquad_kernel": (_cfc_biquad, "coupled"),
    "headneck.simulation.tree_dynamics.passes_kernel": (_tree_passes, "coupled"),
    "headneck.simulation.tree_dynamics.response_signals_kernel": (_tree_response_signals, "coupled"),
}


@pytest.mark.parametrize("kernel", sorted(TWINS))
def test_twin_pair_agrees(kernel, request):
    """The compiled kernel and its numpy twin give the same numbers on random states."""
    check, fixture = CHECKS[kernel]
    check(request.getfixturevalue(fixture))


def test_every_compiled_kernel_is_registered():
    """The gate's kernels and the compiled muscle functions are all in :data:`TWINS`, with a check."""
    gate = {f"headneck.dynamics.kernels.{n}" for n in kernels.__all__ if n != "available"}
    muscle = {f"headneck.muscles._numba.{n}" for n in _numba.__all__
              if callable(getattr(_numba, n)) and hasattr(getattr(_numba, n), "py_func")}
    assert gate | muscle <= set(TWINS), sorted((gate | muscle) - set(TWINS))
    assert set(CHECKS) == set(TWINS)
    for name in TWINS:  # the registry names real objects
        mod, _, attr = name.rpartition(".")
        assert callable(getattr(__import__(mod, fromlist=[attr]), attr)), name


_ROTATION = "time,alpha\n0.0,0.0\n0.01,80.0\n0.03,-40.0\n0.05,0.0\n"


@pytest.mark.parametrize("coupling,extra", [
    ("free", ""),
    ("coupled", '[torso]\nshape = "half-sine"\npeak_acceleration = 60.0\nduration = 0.05\n'
                'rotation_table = "rot.csv"\n[reflex]\nlength_gain = 1.1\nvelocity_gain = 0.1\n'),
    ("free", '[torso]\nshape = "half-sine"\npeak_acceleration = 60.0\nduration = 0.05\n'
             'rotation_table = "rot.csv"\n[reflex]\nlength_gain = 1.1\nvelocity_gain = 0.1\n'),
])
def test_compiled_jacobian_beyond_the_coupled_impact(coupling, extra, tmp_path):
    """The compiled solver Jacobian against its numpy twin where other contributors feed it: the free
    spine (discs and ligaments state their own partials), and the T1 translation and rotation with a delayed
    reflex beside the impact, in both couplings; equal to rounding (1e-12 of the largest entry)."""
    (tmp_path / "rot.csv").write_text(_ROTATION)
    case = parse_case(f'[model]\ncoupling = "{coupling}"\n[muscles]\nexcitation = 0.2\n'
                      '[impact]\nlocation = "ALE"\ntype = "IVI"\n' + extra + '[simulation]\nt_end = 0.06\n',
                      base_dir=tmp_path)
    system = build_system(case, model=load_model("hyoid", coupling=coupling))
    x0 = initial_state(system, case)
    assert system._fused is not None and system._fused.jacobian_ready and system._fused_jacobian_ok
    for k, (_, x) in enumerate(_states(system, x0, 31)):
        t = 0.004 + 0.007 * k  # inside the impact, the torso pulse and the rotation table
        jac = system.jacobian(t, x)
        _close(jac, system.jacobian_generic(t, x), 1e-12, f"solver Jacobian, {coupling}, t = {t}")


class _LaggedJointTorque:
    """A test contributor with a state of its own and its own partials: a torque ``τ_j = s`` [N m] inside
    one joint ``j`` that follows ``gain θ_j + damping θ̇_j`` with the time constant ``tau`` [s]
    (``ṡ = (gain θ_j + damping θ̇_j − s) / tau``), as a first-order actuator would. It has no compiled term,
    so the compiled Jacobian takes its ∂τ/∂s column from ``partials``."""

    n_states = 1

    def __init__(self, nv, joint, gain=40.0, damping=2.0, tau=0.01):
        self.nv, self.j, self.gain, self.damping, self.tau = nv, joint, gain, damping, tau

    def __call__(self, snap, s):
        torque = np.zeros(self.nv)
        torque[self.j] = s[0]
        rate = (self.gain * snap.theta[self.j] + self.damping * snap.theta_dot[self.j] - s[0]) / self.tau
        return torque, np.array([rate])

    def loads(self, snap, s):
        return None, self(snap, s)[0]

    def partials(self, snap, s):
        from headneck.dynamics.partials import Partials

        tau_state = np.zeros((self.nv, 1))
        tau_state[self.j, 0] = 1.0
        xdot_theta, xdot_theta_dot = np.zeros((1, self.nv)), np.zeros((1, self.nv))
        xdot_theta[0, self.j], xdot_theta_dot[0, self.j] = self.gain / self.tau, self.damping / self.tau
        return Partials(tau_state=tau_state, xdot_theta=xdot_theta, xdot_theta_dot=xdot_theta_dot,
                        xdot_state=np.array([[-1.0 / self.tau]]))


def test_compiled_jacobian_with_a_stateful_contributor_of_its_own():
    """A contributor with its own state and partials beside the compiled terms (the contributor protocol
    allows one): the compiled Jacobian's q̈ rows of its state's column (M_r⁻¹ Gᵀ ∂τ/∂s) against the numpy
    twin, to rounding, and not zero (the column the other contributors' states feed)."""
    from headneck.dynamics.system import HeadNeckSystem

    case = parse_case('[muscles]\nexcitation = 0.2\n[impact]\nlocation = "ALE"\ntype = "IVI"\n'
                      '[simulation]\nt_end = 0.02\n')
    base = build_system(case, model=load_model("hyoid"))
    nv = base.model.pin_model.nv
    system = HeadNeckSystem(base.model, base.contributors + [_LaggedJointTorque(nv, nv // 2)], muscles=base.muscles)
    assert system._fused is not None and system._fused.jacobian_ready and system._fused_jacobian_ok
    assert system._fused.generic_rhs  # the actuator goes through the compiled Jacobian's `prepared` columns
    x0 = np.concatenate([initial_state(base, case), [0.0]])
    col = system.n_states - 1
    for k, (rng, x) in enumerate(_states(system, x0, 37)):
        x[col] = rng.normal(scale=5.0)
        t = 0.002 + 0.003 * k
        jac, ref = system.jacobian(t, x), system.jacobian_generic(t, x)
        _close(jac, ref, 1e-12, f"solver Jacobian with a lagged joint torque, t = {t}")
        qdd = slice(system.nq, 2 * system.nq)
        assert np.abs(ref[qdd, col]).max() > 0.0
        _close(jac[qdd, col], ref[qdd, col], 1e-12, "the state's q̈ column")  # to its own scale
