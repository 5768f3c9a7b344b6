"""The run's constant states out of the stiff solver (headneck.dynamics.reduction): which states are frozen,
that they are constant along a reduced run, that the reduced run is the full one to the solver's tolerance,
and that the stored result is the full state."""

import h5py
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from headneck.compiled import enabled
from headneck.dynamics.integration import integrate
from headneck.dynamics.reduction import Reduction, frozen_mask, reduction_for
from headneck.io.case import parse_case
from headneck.simulation.run import _breakpoints, build_system, initial_state, run_case, simulate_file
from headneck.studies.design import load_design

#: a short IVI impact from t = 0 (the pulse's 13 ms, data/impacts/types.toml), the study's muscles: a
#: constant excitation 0.05 and the initial activation equal to it (data/studies/paper63.toml, decision 2)
SHORT = ('[muscles]\nexcitation = 0.05\n[impact]\nlocation = "AC"\ntype = "IVI"\nonset = 0.0\n'
         '[simulation]\nt_end = 0.015\noutput_step = 1e-4\n')


def _system(text):
    case = parse_case(text)
    system = build_system(case)
    return case, system, initial_state(system, case)


def _activation_rows(system):
    sl = system.slice_of(system.muscles)
    return np.arange(sl.start, sl.start + system.muscles.n)


def test_the_study_case_freezes_exactly_its_activations():
    design = load_design("data/studies/paper63.toml")
    case, system, x0 = _system(design.case("AC_EM1.4_LVI").case_text)
    mask = frozen_mask(system, x0)
    expected = np.zeros(system.n_states, dtype=bool)
    expected[_activation_rows(system)] = True
    assert system.n_states == 156 and mask.sum() == 72
    np.testing.assert_array_equal(mask, expected)
    red = reduction_for(system, x0, system.rhs, system.jacobian, method=case.simulation.method)
    assert red is not None and red.x0.shape == (84,)


@pytest.mark.parametrize("extra", [
    "initial_activation = 0.1\n",  # a0 != u: the activations rise
])
def test_nothing_is_frozen_when_the_activation_is_not_at_its_fixed_point(extra):
    _, system, x0 = _system(SHORT + extra)
    assert not frozen_mask(system, x0).any()
    assert reduction_for(system, x0, system.rhs, system.jacobian) is None


def test_nothing_is_frozen_for_a_time_varying_excitation(tmp_path):
    table = tmp_path / "u.csv"
    table.write_text("time,default\n0.0,0.05\n0.01,0.2\n")  # starts at a0 = u(0), then rises
    _, system, x0 = _system(SHORT.replace("excitation = 0.05", f'excitation = "{table.as_posix()}"'))
    np.testing.assert_array_equal(x0[_activation_rows(system)], 0.05)
    assert not frozen_mask(system, x0).any()


def test_a_reflex_case_is_never_reduced():
    text = SHORT.replace("t_end = 0.015", "t_end = 0.003") + "[reflex]\nlength_gain = 5.0\nvelocity_gain = 0.5\n"
    _, system, x0 = _system(text)
    assert not frozen_mask(system, x0).any()  # the reflex's excitation depends on the history
    res = run_case(parse_case(text))
    assert res.success and res.attrs["solver"]["constant_states"] == 0


def test_per_muscle_constants_freeze_the_muscles_at_their_own_fixed_point():
    """Per-muscle excitations, one of them 0 (clamped to MIN_ACTIVATION 0.01 in Eq. (3) and in a0), a
    common initial activation 0.05: only the muscles whose excitation is 0.05 are at their fixed point."""
    _, system, x0 = _system(SHORT)
    names = list(system.model.muscle_names)
    text = SHORT.replace("excitation = 0.05", f'excitation = {{ default = 0.05, {names[0]} = 0.0, '
                                               f'{names[1]} = 0.3 }}')
    _, system, x0 = _system(text)
    rows = _activation_rows(system)
    np.testing.assert_array_equal(x0[rows[:2]], [0.01, 0.3])
    assert frozen_mask(system, x0)[rows].all()
    _, system, x0 = _system(text + "initial_activation = 0.05\n")
    mask = frozen_mask(system, x0)
    assert not mask[rows[:2]].any() and mask[rows[2:]].all() and mask.sum() == len(rows) - 2


def _reduced_and_full(text):
    case, system, x0 = _system(text)
    sim = case.simulation
    out = {}
    with threadpool_limits(limits=1, user_api="blas"):
        for reduce in (False, True):
            red = reduction_for(system, x0, system.rhs, system.jacobian) if reduce else None
            fun, jac, y0 = (red.fun, red.jac, red.x0) if red else (system.rhs, system.jacobian, x0)
            res = integrate(fun, y0, sim.t_end, jac=jac, rtol=sim.rtol, atol=sim.atol, output_step=sim.output_step,
                            breakpoints=_breakpoints(system, case))
            assert res.success, res.message
            out[reduce] = (res.t, red.expand(res.x) if red else res.x, red)
    return case, system, x0, out


@pytest.fixture(scope="module")
def short_runs():
    return _reduced_and_full(SHORT.replace("t_end = 0.015", "t_end = 0.05"))  # the pulse and 37 ms after


def test_the_full_rhs_is_exactly_zero_in_the_frozen_rows_along_a_reduced_run(short_runs):
    _, system, x0, out = short_runs
    t, x, red = out[True]
    frozen = red.frozen
    assert frozen.sum() == 72 and x.shape == (len(t), system.n_states)
    np.testing.assert_array_equal(x[:, frozen], np.broadcast_to(x0[frozen], x[:, frozen].shape))
    for i in range(0, len(t), 10):
        f = system.rhs(float(t[i]), x[i].copy())
        assert np.all(f[frozen] == 0.0), t[i]
        assert np.any(f[~frozen] != 0.0)  # the fibers and the head move
    # a reduced jac is the full one's kept block (C-contiguous), at the same point
    xr = x[50, red.keep]
    jr = red.jac(float(t[50]), xr)
    full = system.jacobian(float(t[50]), x[50].copy())
    assert jr.flags.c_contiguous
    np.testing.assert_array_equal(jr, full[np.ix_(red.keep, red.keep)])
    np.testing.assert_array_equal(red.fun(float(t[50]), xr), system.rhs(float(t[50]), x[50].copy())[red.keep])


def test_reduced_and_full_runs_agree_to_the_solvers_tolerance(short_runs):
    """Every state of the reduced run within atol + rtol max|x| of the full run's, rtol and atol the
    case's [simulation] settings (the defaults of headneck.io.case_settings.SimulationSettings, 1e-6 and
    1e-8, as the study's data/studies/paper63.toml, decision 5); the runs differ by rounding only (the LU
    of another matrix), which the solver's error control keeps at O(rtol)."""
    case, system, _, out = short_runs
    (tf, xf, _), (tr, xr, _) = out[False], out[True]
    np.testing.assert_array_equal(tf, tr)
    sim = case.simulation
    scale = np.abs(xf).max(axis=0)
    err = np.abs(xr - xf) / (sim.atol + sim.rtol * scale)
    assert err.max() <= 1.0, (err.max(), int(np.argmax(err.max(axis=0))))
    assert np.abs(xf[-1, :system.nq] - xf[0, :system.nq]).max() > 1e3 * sim.rtol  # the head has moved


def test_reduction_embeds_and_expands_in_state_order():
    """A linear ODE with constant states between the moving ones: the reduced fun and jac see the frozen
    values at their places, and the expansion puts every column back."""
    a = np.array([[-1.0, 2.0, 0.0, 3.0], [0.0, 0.0, 0.0, 0.0], [1.0, 5.0, -2.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    x0 = np.array([1.0, 2.0, 3.0, 4.0])
    red = Reduction(lambda t, x: a @ x, lambda t, x: a.copy(), x0, np.array([False, True, False, True]))
    np.testing.assert_array_equal(red.keep, [0, 2])
    np.testing.assert_array_equal(red.fun(0.0, np.array([1.0, 3.0])), [-1 + 4 + 12, 1 + 10 - 6])
    np.testing.assert_array_equal(red.jac(0.0, red.x0), [[-1.0, 0.0], [1.0, -2.0]])
    np.testing.assert_array_equal(red.expand(np.array([[7.0, 8.0], [9.0, 10.0]])),
                                  [[7.0, 2.0, 8.0, 4.0], [9.0, 2.0, 10.0, 4.0]])


@pytest.mark.parametrize("compiled", [True, False])
def test_the_systems_reduced_jacobian_is_the_full_ones_sub_matrix(compiled, monkeypatch):
    """The study case's reduced Jacobian, formed without the frozen columns by the compiled call (or cut out of the
    full one on the numpy twins, where this checks Reduction.embed only), is exactly the full Jacobian's kept rows
    and columns, at the initial state and at a moved one, after the right-hand side there (as LSODA calls them:
    the paths of that call reused) and alone (after kinematics at another state: the compiled call runs the
    right-hand side itself); the reduced right-hand side is the full one's kept entries."""
    if not compiled:
        monkeypatch.setenv("HEADNECK_NO_NUMBA", "1")
    elif not enabled():  # the compiled call is this variant's subject; [False] checks the numpy path
        pytest.skip("the compiled reduced Jacobian: numba is not installed or HEADNECK_NO_NUMBA is set")
    design = load_design("data/studies/paper63.toml")
    case, system, x0 = _system(design.case("AC_EM1.4_LVI").case_text)
    red = reduction_for(system, x0, system.rhs, system.jacobian, method=case.simulation.method)
    kept = np.ix_(red.keep, red.keep)
    moved = red.x0.copy()
    moved[:system.nq] += 0.05
    moved[system.nq:2 * system.nq] = np.linspace(-2.0, 3.0, system.nq)
    if compiled:  # the reduced Jacobian is formed by the compiled call (else it would be cut out of the full one)
        assert system._direct and system._fused.jacobian_ready
    for xr, other in ((red.x0, moved), (moved, red.x0)):
        for t in (0.002, 0.004):
            f = red.fun(t, xr)
            np.testing.assert_array_equal(f, system.rhs(t, red.embed(xr).copy())[red.keep])
            red.fun(t, xr)
            jac = red.jac(t, xr)
            assert jac.shape == (84, 84) and jac.flags.c_contiguous
            np.testing.assert_array_equal(jac, system.jacobian(t, red.embed(xr).copy())[kept])
            system.snapshot(t, red.embed(other).copy())  # the kinematics elsewhere: no right-hand side to reuse
            np.testing.assert_array_equal(red.jac(t, xr), jac)


def test_the_stored_file_holds_the_full_state(tmp_path):
    case_file = tmp_path / "short.toml"
    case_file.write_text(SHORT.replace("t_end = 0.015", "t_end = 0.005"))
    out = tmp_path / "short.h5"
    result = simulate_file(case_file, out)
    full = run_case(parse_case(case_file.read_text()), freeze_constant_states=False)
    assert result.success and result.attrs["solver"]["constant_states"] == 72
    assert full.attrs["solver"]["constant_states"] == 0
    with h5py.File(out, "r") as h5:
        assert int(h5.attrs["solver_constant_states"]) == 72
        for name, (data, _, _) in full.datasets.items():
            assert h5[name].shape == np.shape(data), name
        act = h5["/muscles/activation"][()]
        assert act.shape == (51, 72)
        np.testing.assert_array_equal(act, 0.05)
        assert h5["/muscles/fiber_length"].shape == (51, 72)
        np.testing.assert_allclose(h5["/coordinates/q"][()], full.datasets["/coordinates/q"][0], rtol=0, atol=1e-7)


def test_a_progress_callback_keeps_the_systems_reduced_rhs(monkeypatch):
    """With a progress callback (``headneck simulate`` without -q) the reduction is still given the system's own
    ``rhs`` (so that the system forms the reduced right-hand side itself), the callback is called at increasing
    times up to t_end, and the trajectory is the quiet run's, bit for bit."""
    import headneck.simulation.run as run

    given = []

    def spy(system, x0, fun, jac, **kw):
        given.append(fun == system.rhs)
        return reduction_for(system, x0, fun, jac, **kw)

    monkeypatch.setattr(run, "reduction_for", spy)
    case = parse_case(SHORT.replace("t_end = 0.015", "t_end = 0.005"))
    times = []
    reported = run_case(case, progress=times.append)
    quiet = run_case(case)
    assert given == [True, True]
    assert len(times) > 2 and np.all(np.diff(times) >= 0) and times[-1] == 0.005
    assert reported.attrs["solver"]["nfev"] == quiet.attrs["solver"]["nfev"]
    for name, (data, _, _) in quiet.datasets.items():
        np.testing.assert_array_equal(reported.datasets[name][0], data, err_msg=name)
