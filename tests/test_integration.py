"""headneck.dynamics.integration: LSODA in one odeint call a segment against SciPy's stepped LSODA class.

``on_step`` (a no-op here) keeps a run on the stepped class, so each test runs both paths in the
same process. The two take the same steps (odeint is given the class's first step), so their
evaluation counts and the states at the segment ends are equal to the bit; the samples between
steps come from two interpolants of the same steps and agree to about the local tolerance (< 3 in
max |Δx| / (rtol |x| + atol)).
"""

import warnings

import numpy as np
import pytest
from scipy.linalg import expm

from headneck.dynamics.integration import _lsoda_first_step, integrate
from headneck.errors import ValidityLimitReached


def _stepped(*args, **kw):
    """:func:`integrate` on SciPy's stepped LSODA class (an ``on_step`` keeps it there)."""
    return integrate(*args, on_step=lambda t_old, t_new, dense: None, **kw)


def _assert_same_run(new, old, rerun_from, rtol, atol):
    """The same output times; the rows from ``rerun_from`` [s] on (a segment re-run on the stepped class)
    equal to the bit, the earlier ones (odeint's interpolant) within about the tolerance."""
    np.testing.assert_array_equal(new.t, old.t)
    again = new.t >= rerun_from
    np.testing.assert_array_equal(new.x[again], old.x[again])
    assert np.max(np.abs(new.x - old.x) / (rtol * np.abs(old.x) + atol)) < 3.0


class _Counted:
    """``f(t, x)`` that counts its calls."""

    def __init__(self, f):
        self.f, self.n = f, 0

    def __call__(self, t, x):
        self.n += 1
        return self.f(t, x)


# a stiff linear system ẋ = A x + B u(t), eigenvalues -1 and -2000 (a rotation mixes them), u a step at
# t = 0.3 s: exact solution x(t) = x_eq + expm(A (t - t_k)) (x(t_k) - x_eq) on each piece
_V = np.array([[np.cos(0.4), -np.sin(0.4)], [np.sin(0.4), np.cos(0.4)]])
_A = _V @ np.diag([-1.0, -2000.0]) @ _V.T
_B = np.array([1.0, 3.0])
_T_STEP = 0.3


def _u(t):
    return 1.0 if t >= _T_STEP else 0.0


def _stiff_rhs(t, x):
    return _A @ x + _B * _u(t)


def _stiff_jac(t, x):
    return _A.copy()


def _stiff_exact(t, x0):
    x_eq = -np.linalg.solve(_A, _B)
    out = []
    x_step = expm(_A * _T_STEP) @ x0
    for ti in t:
        out.append(expm(_A * ti) @ x0 if ti < _T_STEP else x_eq + expm(_A * (ti - _T_STEP)) @ (x_step - x_eq))
    return np.array(out)


def test_odeint_path_takes_the_stepped_class_steps_on_a_stiff_problem_with_a_breakpoint():
    """Closed-form stiff problem, restarted at the load's step: the odeint path (one call a segment)
    and the stepped class make the same evaluations and Jacobians and end each segment in the same
    state to the bit; every sample agrees to about the tolerance between them and to a few tens of
    tolerances with the exact solution."""
    x0 = np.array([1.0, -0.5])
    rtol, atol = 1e-6, 1e-9
    kw = dict(jac=_stiff_jac, rtol=rtol, atol=atol, output_step=0.01, breakpoints=[_T_STEP])
    f_new, f_old = _Counted(_stiff_rhs), _Counted(_stiff_rhs)
    new = integrate(f_new, x0, 1.0, **kw)
    old = _stepped(f_old, x0, 1.0, **kw)
    assert new.success and old.success
    assert new.stats["odeint_segments"] == new.stats["segments"] == 2 and old.stats["odeint_segments"] == 0
    assert new.stats["nfev"] == old.stats["nfev"] == f_new.n == f_old.n
    assert new.stats["njev"] == old.stats["njev"] > 0
    np.testing.assert_array_equal(new.t, old.t)
    i_step = int(np.flatnonzero(np.isclose(new.t, _T_STEP))[0])
    np.testing.assert_array_equal(new.x[[i_step, -1]], old.x[[i_step, -1]])  # the segments' ends
    ewt = rtol * np.abs(old.x) + atol
    assert np.max(np.abs(new.x - old.x) / ewt) < 1.0
    exact = _stiff_exact(new.t, x0)
    assert np.max(np.abs(new.x - exact) / ewt) < 50.0


def test_the_first_step_is_the_one_lsoda_chooses_for_the_whole_segment():
    """odeint chooses its first step for its first output time, the class for the segment's end: a
    wrong _lsoda_first_step makes the odeint path take other steps (other evaluation counts)."""
    x0 = np.array([1.0, -0.5])
    f0 = _stiff_rhs(0.0, x0)
    h_seg = _lsoda_first_step(f0, x0, 0.0, _T_STEP, 1e-6, 1e-9)
    h_first_output = _lsoda_first_step(f0, x0, 0.0, 0.01, 1e-6, 1e-9)
    assert 0.0 < h_first_output < h_seg  # w0 = max(|a|, |b|) enters the formula
    for a in (0.0, 0.125):
        kw = dict(jac=_stiff_jac, rtol=1e-7, atol=1e-10, output_step=0.001)
        new = integrate(_stiff_rhs, x0, 0.2 + a, breakpoints=[a], **kw)
        old = _stepped(_stiff_rhs, x0, 0.2 + a, breakpoints=[a], **kw)
        assert new.stats["nfev"] == old.stats["nfev"] and new.stats["njev"] == old.stats["njev"]
        np.testing.assert_array_equal(new.x[-1], old.x[-1])


def test_odeint_path_on_a_short_real_case():
    """The coupled 156-state model, AC IVI impact with its onset breakpoint, 40 ms: same evaluation
    counts, same final state, samples within about the tolerance; stats filled (the time
    inside the right-hand side and the Jacobian within the wall time, one LU a Jacobian)."""
    from headneck.io.case import parse_case
    from headneck.simulation.run import _breakpoints, build_system, initial_state

    case = parse_case('[impact]\nlocation = "AC"\ntype = "IVI"\nonset = 0.005\n'
                      '[simulation]\nt_end = 0.04\noutput_step = 1e-4\n')
    sim = case.simulation
    system = build_system(case)
    x0 = initial_state(system, case)
    kw = dict(jac=system.jacobian, rtol=sim.rtol, atol=sim.atol, output_step=sim.output_step,
              breakpoints=_breakpoints(system, case))
    new = integrate(system.rhs, x0, sim.t_end, **kw)
    old = _stepped(system.rhs, x0, sim.t_end, **kw)
    assert new.success and old.success and new.stats["odeint_segments"] == new.stats["segments"] >= 2
    for key in ("nfev", "njev", "nlu"):
        assert new.stats[key] == old.stats[key] > 0
    assert new.stats["nlu"] == new.stats["njev"]
    np.testing.assert_array_equal(new.t, old.t)
    np.testing.assert_array_equal(new.x[-1], old.x[-1])
    ewt = sim.rtol * np.abs(old.x) + sim.atol
    assert np.max(np.abs(new.x - old.x) / ewt) < 3.0
    st = new.stats
    assert st["rhs_time_s"] > 0.0 and st["jacobian_time_s"] > 0.0
    assert st["rhs_time_s"] + st["jacobian_time_s"] <= st["wall_time_s"] and st["cpu_time_s"] > 0.0


def test_a_validity_limit_keeps_the_outputs_before_it_and_its_time():
    """A right-hand side that leaves its validity past t = 0.537 s: "stopped" with the reason and the
    time of the evaluation that raised; the outputs up to the last output time before it, the
    stepped class's to the bit (the segment is re-run there); the abandoned odeint attempt's
    evaluations counted in nfev."""
    raised = []

    def fun(t, x):
        if t > 0.537:
            raised.append(t)
            raise ValidityLimitReached("the stand-in limit", t=t, reason="stand-in")
        return _stiff_rhs(t, x)

    x0 = np.array([1.0, -0.5])
    kw = dict(jac=_stiff_jac, rtol=1e-6, atol=1e-9, output_step=0.01, breakpoints=[_T_STEP])
    counted = _Counted(fun)
    new = integrate(counted, x0, 1.0, **kw)
    old = _stepped(fun, x0, 1.0, **kw)
    assert new.status == old.status == "stopped" and new.stop_reason == "stand-in"
    assert new.message == old.message == "the stand-in limit"
    assert new.stop_time == old.stop_time == raised[-1] and 0.537 < new.stop_time < 0.6
    assert _T_STEP < new.t[-1] <= new.stop_time  # the first segment and the second's completed steps
    _assert_same_run(new, old, _T_STEP, 1e-6, 1e-9)
    assert new.stats["rerun_segments"] == 1 and new.stats["odeint_segments"] == 1
    assert new.stats["nfev"] == counted.n > old.stats["nfev"]


def test_the_budget_gives_failed_with_its_message_and_the_outputs_before_it():
    """max_evaluations runs out in the second segment: "failed" naming max_evaluations, the outputs
    up to there as the stepped class gives them (the re-run has the budget the segment had at its
    start), nfev counting the abandoned attempt too."""
    x0 = np.array([1.0, -0.5])
    kw = dict(jac=_stiff_jac, rtol=1e-6, atol=1e-9, output_step=0.001, breakpoints=[_T_STEP])
    full = integrate(_stiff_rhs, x0, 1.0, **kw)
    first = integrate(_stiff_rhs, x0, _T_STEP, **{**kw, "breakpoints": []})
    budget = first.stats["nfev"] + 3 * (full.stats["nfev"] - first.stats["nfev"]) // 4
    counted = _Counted(_stiff_rhs)
    new = integrate(counted, x0, 1.0, max_evaluations=budget, **kw)
    old = _stepped(_stiff_rhs, x0, 1.0, max_evaluations=budget, **kw)
    assert new.status == old.status == "failed" and new.stop_reason == ""
    assert f"stopped after {budget} right-hand-side evaluations (max_evaluations)" in new.message
    # the same message, and the evaluations made in all (the abandoned one-call attempt included)
    assert new.message == old.message + (f"; {new.stats['nfev']} evaluations in all, the segment's first attempt "
                                         f"(one odeint call, its trajectory lost) included")
    assert _T_STEP < new.t[-1] < 1.0
    _assert_same_run(new, old, _T_STEP, 1e-6, 1e-9)
    assert new.stats["rerun_segments"] == 1
    assert old.stats["nfev"] == budget  # evaluations made, not the refused one
    assert new.stats["nfev"] == counted.n == budget + (budget - first.stats["nfev"])


def test_a_solver_failure_is_the_result_message_not_a_warning():
    """LSODA giving up mid-segment (pure relative tolerance on a decay towards 0: "Excess accuracy
    requested"): status "failed" with ODEPACK's reason and time in the message, no ODEintWarning or
    "lsoda:" warning reaching the user, the outputs up to the failure as the stepped class's."""
    kw = dict(jac=lambda t, x: np.full((1, 1), -100.0), atol=0.0, output_step=0.5, breakpoints=[2.0])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        new = integrate(lambda t, x: -100.0 * x, np.ones(1), 20.0, **kw)
        old = _stepped(lambda t, x: -100.0 * x, np.ones(1), 20.0, **kw)
    assert [str(w.message) for w in caught] == []
    assert new.status == old.status == "failed"
    assert new.message.startswith("LSODA: Excess accuracy requested") and "(at t = " in new.message
    assert new.message == old.message
    assert 2.0 < new.t[-1] < 20.0
    _assert_same_run(new, old, 2.0, 1e-6, 0.0)


@pytest.mark.parametrize("stepped", [False, True])
def test_a_non_finite_state_fails(stepped):
    """A right-hand side turning NaN (LSODA itself carries it on): "failed", the state not finite."""
    run = _stepped if stepped else integrate
    res = run(lambda t, x: np.full_like(x, np.nan) if t > 0.5 else -x, np.ones(1), 2.0, output_step=0.1,
              breakpoints=[1.0])
    assert res.status == "failed" and res.message == "the state is not finite at t = 1 s"
    before = res.t < 0.5
    np.testing.assert_allclose(res.x[before, 0], np.exp(-res.t[before]), rtol=1e-4)


@pytest.mark.parametrize("options", [
    {"atol": np.array([1e-9, 1e-7])},  # per-state atol
    {"max_step": 0.004},  # odeint's hmax as the class's max_step
    {"jac": None},  # both difference fun
    {"output_step": 0.003, "breakpoints": [0.1234]},  # a breakpoint and t_end off the output grid
])
def test_odeint_path_takes_the_class_steps_with_the_other_options(options):
    """The same evaluations and end state with per-state atol, a largest step, finite-difference
    Jacobians, and a breakpoint and end time off the output grid."""
    kw = {"jac": _stiff_jac, "rtol": 1e-6, "atol": 1e-9, "output_step": 0.01, "breakpoints": [_T_STEP], **options}
    x0 = np.array([1.0, -0.5])
    new = integrate(_stiff_rhs, x0, 0.5001, **kw)
    old = _stepped(_stiff_rhs, x0, 0.5001, **kw)
    assert new.success and old.success and new.stats["odeint_segments"] == new.stats["segments"]
    assert (new.stats["nfev"], new.stats["njev"]) == (old.stats["nfev"], old.stats["njev"])
    np.testing.assert_array_equal(new.t, old.t)
    assert new.t[-1] == 0.5001
    np.testing.assert_array_equal(new.x[-1], old.x[-1])
    assert np.max(np.abs(new.x - old.x) / (1e-6 * np.abs(old.x) + kw["atol"])) < 3.0


def test_an_rtol_below_100_epsilons_warns_and_is_raised_to_it():
    """As SciPy's LSODA class did (validate_tol): rtol < 100 eps is raised to 100 eps with a warning, on the odeint
    path too, and the run equals one at 100 eps."""
    x0 = np.array([1.0, -0.5])
    eps100 = 100 * np.finfo(float).eps
    with pytest.warns(UserWarning, match="below 100 machine epsilons"):
        small = integrate(_stiff_rhs, x0, 0.01, jac=_stiff_jac, rtol=1e-17, atol=1e-12, output_step=0.001)
    at = integrate(_stiff_rhs, x0, 0.01, jac=_stiff_jac, rtol=eps100, atol=1e-12, output_step=0.001)
    np.testing.assert_array_equal(small.x, at.x)


def test_a_warning_raised_in_fun_shows_once_a_run_not_once_a_segment():
    """The solvers' own warnings are silenced in one block a run: a "default"-action warning from the
    right-hand side shows once, as without headneck's filtering, not once per segment (entering a warnings
    block resets Python's once-per-location registry: reviewer finding)."""
    def f(t, x):
        warnings.warn("from the right-hand side", RuntimeWarning)  # one location, every call
        return _stiff_rhs(t, x)

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("default")
        res = integrate(f, np.array([1.0, -0.5]), 0.8, jac=_stiff_jac, rtol=1e-6, atol=1e-9, output_step=0.01,
                        breakpoints=[0.2, 0.4, 0.6])
    assert res.success and res.stats["segments"] == 4
    assert sum("from the right-hand side" in str(w.message) for w in seen) == 1
