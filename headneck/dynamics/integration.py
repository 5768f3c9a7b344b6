"""Stiff time integration with SciPy, split at the load's discontinuities.

The integrator knows nothing about muscles or bodies: it integrates ``ẋ = f(t, x)`` with an optional
Jacobian, restarting at every breakpoint (pulse onset and end, excitation knots) so that no step
straddles a discontinuity, and samples the solution on a fixed output grid.

LSODA without ``on_step`` runs each segment in one :func:`scipy.integrate.odeint` call (ODEPACK's
loop in compiled code, its own interpolation at the output times) instead of stepping SciPy's
:class:`~scipy.integrate.LSODA` class from Python: given the class's first step (its only
difference, :func:`_lsoda_first_step`), both take the same steps, evaluations and Jacobians, and
reach each breakpoint in the same state to the bit; the output samples between steps differ by
the two interpolants (odeint's ``intdy`` at the order of the next step, the class's polynomial at
the order of the last one): by about the local error tolerance (max |Δx| / (rtol |x| + atol) 0.16-1.7
on the study's AC EM1.4 LVI, IVI and HVI cases), never accumulating. A segment that odeint
cannot finish (a validity limit, the evaluation budget, a solver failure) is integrated again from
its start by the stepped class, which keeps every output time up to the failure.
"""

from __future__ import annotations

import contextlib
import math
import time as _time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import BDF, LSODA, ODEintWarning, Radau, odeint

from ..errors import ValidityLimitReached

__all__ = ["IntegrationResult", "integrate", "output_times", "METHODS", "STATUSES"]

#: A run's status: it reached t_end; it left the model's domain of validity (a
#: :class:`headneck.errors.ValidityLimitReached`, e.g. a bushing at gimbal lock) and stopped there; or
#: the solver failed, its budget ran out or the state became non-finite.
STATUSES = ("success", "stopped", "failed")

#: SciPy methods suitable for the stiff muscle-tendon states.
_SOLVERS = {"LSODA": LSODA, "BDF": BDF, "Radau": Radau}
METHODS = tuple(_SOLVERS)


@dataclass
class IntegrationResult:
    """A sampled trajectory with its status (the result of :func:`integrate`).

    Attributes
    ----------
    t : ndarray (n,) [s]
        Output times reached (all of the grid on success, a prefix when stopped or failed).
    x : ndarray (n, n_states)
    status : str
        One of :data:`STATUSES`: ``"success"``, ``"stopped"`` (the model's domain of validity was
        left: ``stop_reason`` at ``stop_time``) or ``"failed"``.
    message : str
        The solver's message, or the validity limit's.
    stats : dict
        nfev (evaluations of ``fun`` made), njev, nlu (LU factorizations of the iteration matrix:
        LSODA makes one after each Jacobian, so odeint's ``nje`` counts both, as SciPy's LSODA class
        reports), segments, odeint_segments (those done by one odeint call), rerun_segments (those
        odeint could not finish, integrated again by the stepped class: the abandoned attempt's
        evaluations are in nfev, its Jacobians, counted as calls of ``jac``, in njev and nlu),
        wall_time_s, cpu_time_s (the process's CPU time [s]: on a shared machine the steadier
        figure), and the wall time spent inside the right-hand side and the Jacobian, rhs_time_s and
        jacobian_time_s [s] (the rest is the solver's own work). Without ``jac`` SciPy differences
        ``fun`` itself: that time counts as rhs_time_s.
    stop_reason : str
        The validity limit reached (status ``"stopped"``), else ``""``.
    stop_time : float
        Time [s] at which it was reached (NaN unless stopped).
    """

    t: np.ndarray
    x: np.ndarray
    status: str
    message: str
    stats: dict = field(default_factory=dict)
    stop_reason: str = ""
    stop_time: float = float("nan")

    @property
    def success(self):
        return self.status == "success"


def output_times(t_end, output_step):
    """The output grid 0, h, 2h, ..., t_end [s] (t_end included even if not a multiple of h)."""
    n = int(np.floor(t_end / output_step + 1e-9))
    t = np.minimum(np.arange(n + 1) * output_step, t_end)
    if t_end - t[-1] > 1e-9 * output_step:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end  # exactly t_end, never a rounding ulp past it (solve_ivp's t_span)
    return t


class _BudgetExceeded(Exception):
    pass


def _timed(f, spent, calls, slot, limit=None, budget=None):
    """``f(t, x)`` that adds its own wall time [s] to ``spent[slot]`` and counts its calls in ``calls[slot]``; with a
    ``limit`` it first raises :class:`_BudgetExceeded` once ``calls[slot] - budget[0]`` calls have reached it (the
    evaluation budget; one Python frame a call for both). One body for both uses: the ``limit is not None`` test is
    one compare a call, measured against two bodies on a trivial ``f`` (alternated, min of 7 x 300,000 calls): the
    Jacobian's use +4-5 ns, the right-hand side's within the noise (-2 to -5 ns), of ~30 us a right-hand side."""
    clock = _time.perf_counter

    def timed(t, x):
        if limit is not None and calls[slot] - budget[0] >= limit:
            raise _BudgetExceeded(t)
        calls[slot] += 1
        t0 = clock()
        try:
            return f(t, x)
        finally:
            spent[slot] += clock() - t0

    return timed


#: What odeint reports when a call reached its last output time (SciPy's ``_msgs[2]``); any other
#: message sends the segment to the stepped class (a changed wording would only cost time).
_ODEINT_SUCCESS = "Integration successful."
#: odeint's limit of steps between two output times: none of its own (the largest int32 ODEPACK's
#: iwork holds); the budget is ``max_evaluations``, as for the stepped class, which has no limit.
_ODEINT_MXSTEP = 2**31 - 1
#: Exceptions from ``fun`` or ``jac`` that end a run with a status (anything else propagates).
_RUN_ENDING = (_BudgetExceeded, ValidityLimitReached, ValueError, FloatingPointError, np.linalg.LinAlgError)


@contextlib.contextmanager
def _quiet_solvers():
    """One warnings block for a whole run, ignoring odeint's ``ODEintWarning`` and scipy.integrate.ode's
    "lsoda: <reason>" (both reasons go in the result's message). One a run, not one a segment: entering
    ``catch_warnings`` resets the warnings registry, so a warning raised in ``fun`` would show once per
    segment. Not thread-safe (Python's warning filters are process-wide)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ODEintWarning)
        warnings.filterwarnings("ignore", message="lsoda: ", category=UserWarning)
        yield


def _lsoda_rtol(rtol):
    """rtol as SciPy's LSODA class uses it (``validate_tol``: at least 100 machine epsilons), with the warning
    that class gave (the odeint path never shows it SciPy's)."""
    eps100 = 100 * np.finfo(float).eps
    if np.any(np.asarray(rtol) < eps100):
        warnings.warn(f"rtol {np.min(rtol):.3g} is below 100 machine epsilons: LSODA uses {eps100:.3g} there",
                      UserWarning, stacklevel=3)
        return np.maximum(rtol, eps100)
    return rtol


def _lsoda_first_step(f0, x, a, b, rtol, atol):
    """The first step [s] LSODA computes on its first call from ``a`` with ``tout = b`` [s].

    ODEPACK's DLSODA, block C (Hindmarsh 1983, "ODEPACK, a systematized collection of ODE solvers";
    SciPy's ``lsoda.c``, which keeps the formula and its constants):
    ``h0⁻² = 1/(tol w0²) + tol ‖f0‖²`` with ``w0 = max(|a|, |b|)``, ``tol = max(rtol)`` kept in
    [100 ε, 1e-3], ``‖·‖`` the max norm weighted by ``1/(rtol |x| + atol)``, and ``h0 <= b − a``.
    SciPy's LSODA class calls DLSODA with ``tout = t_bound`` (the segment's end), odeint with its
    first output time, so odeint is given this value as ``h0`` to start as the class does; the
    same operations in the same order give the same number.

    Parameters
    ----------
    f0 : ndarray (n,)
        ``fun(a, x)`` [state units/s].
    x : ndarray (n,)
        State at ``a``.
    a, b : float
        Start and end of the segment [s], ``b > a``.
    rtol, atol : float or ndarray
        The solver's tolerances (rtol as :func:`_lsoda_rtol` gives it).
    """
    eps = np.finfo(float).eps
    tdist = abs(b - a)
    w0 = max(abs(a), abs(b))
    tol = min(max(float(np.max(rtol)), 100.0 * eps), 0.001)
    weight = 1.0 / (rtol * np.abs(x) + atol)
    norm = float(np.fmax.reduce(np.abs(f0) * weight, initial=0.0))  # C's fmax: NaN ignored
    total = 1.0 / (tol * w0 * w0) + tol * norm * norm
    return min(1.0 / math.sqrt(total), tdist)


def _odeint_segment(fun, jac, x, a, b, todo, rtol, atol, max_step):
    """One :func:`scipy.integrate.odeint` call from ``a`` to ``b`` [s] (``b`` its critical time).

    Returns ``(rows, x_b, info)``: the states at ``todo`` (n_out, n), the state at ``b`` and odeint's
    info dict, or ``None`` for ``rows`` and ``x_b`` when odeint stopped short of ``b`` (its rows
    past the failure are not filled). Exceptions of ``fun`` and ``jac`` propagate.
    """
    f0 = np.asarray(fun(a, x), dtype=float)
    h0 = _lsoda_first_step(f0, x, a, b, rtol, atol)
    first = True

    def f(t, y):
        nonlocal first
        # LSODA's own first evaluation, at (a, x): the one just made for h0
        if first:
            first = False
            if t == a and np.array_equal(y, x):
                return f0
        return fun(t, y)

    tt = np.concatenate(([a], todo)) if len(todo) and todo[-1] == b else np.concatenate(([a], todo, [b]))
    # its failure messages come back in info["message"] (ODEintWarning silenced by integrate's _quiet_solvers)
    y, info = odeint(f, x, tt, Dfun=jac, full_output=True, rtol=rtol, atol=atol, tcrit=[b], h0=h0,
                     hmax=max_step if np.isfinite(max_step) else 0.0, mxstep=_ODEINT_MXSTEP, tfirst=True)
    if info["message"] != _ODEINT_SUCCESS:
        return None, None, info
    return y[1:len(todo) + 1], y[-1], info


def integrate(fun, x0, t_end, *, jac=None, method="LSODA", rtol=1e-6, atol=1e-8, output_step=1e-4,
              breakpoints=(), max_step=np.inf, progress=None, max_evaluations=None, on_step=None):
    """Integrate ``ẋ = fun(t, x)`` from 0 to ``t_end`` [s], sampled every ``output_step`` [s].

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(t, x) -> (n_states,)``.
    x0 : ndarray (n_states,)
        Initial state at t = 0.
    t_end : float
        End time [s].
    jac : callable, optional
        ``jac(t, x) -> (n_states, n_states)``; finite differences by SciPy when absent.
    method : {"LSODA", "BDF", "Radau"}
        SciPy's stiff (or stiffness-switching) methods. LSODA without ``on_step``: one
        :func:`scipy.integrate.odeint` call a segment (see the module's note).
    rtol, atol : float
        Tolerances of the solver.
    output_step : float
        Output sampling step [s].
    breakpoints : iterable of float
        Times [s] where the right-hand side is not smooth; integration restarts there.
    max_step : float
        Largest step [s].
    progress : callable, optional
        ``progress(t)`` called after each segment with the time reached [s].
    max_evaluations : int, optional
        Budget of ``fun`` evaluations; past it the run stops with status ``"failed"``. A segment
        odeint could not finish is re-run with the budget it had at its start, so a run that runs out
        makes at most twice the budget's evaluations in all (the price of keeping its trajectory up to
        the last step; a run stopped at a validity limit likewise pays its last segment about twice).
    on_step : callable, optional
        ``on_step(t_old, t_new, dense)`` after every accepted step [s], with the step's dense output
        ``dense(t) -> x`` (e.g. the history of a delay equation, :mod:`headneck.muscles.reflex`).

    Returns
    -------
    IntegrationResult
        Never raises on solver failure: the status is ``"failed"`` with the solver's message and
        the trajectory up to the last output time reached. A
        :class:`headneck.errors.ValidityLimitReached` raised by ``fun`` or ``jac`` gives status
        ``"stopped"`` with its reason and time, the trajectory kept the same way.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    tout = output_times(t_end, output_step)
    cuts = sorted({float(b) for b in breakpoints if 0.0 < b < t_end})
    edges = [0.0, *cuts, float(t_end)]
    xs = [np.asarray(x0, float)[None, :]]  # blocks of output rows
    ts = [np.zeros(1)]
    x = np.asarray(x0, float)
    stats = {"nfev": 0, "njev": 0, "nlu": 0, "segments": 0, "odeint_segments": 0, "rerun_segments": 0}
    status, message = "success", "The solver successfully reached the end of the integration interval."
    stop_reason, stop_time = "", float("nan")
    wall, cpu = _time.perf_counter(), _time.process_time()
    spent = [0.0, 0.0]  # [s] inside fun, inside jac
    calls = [0, 0]  # evaluations of fun, of jac
    budget = [0]  # evaluations of fun not counted against max_evaluations (an abandoned odeint attempt's)
    fun = _timed(fun, spent, calls, 0, max_evaluations, budget)
    if jac is not None:
        jac = _timed(jac, spent, calls, 1)

    whole = method == "LSODA" and on_step is None  # one odeint call a segment
    if method == "LSODA":
        rtol = _lsoda_rtol(rtol)
    kw = {"jac": jac} if jac is not None else {}
    with _quiet_solvers():
        for a, b in zip(edges[:-1], edges[1:]):
            if b - a <= 0.0:
                continue
            todo = tout[(tout > a) & (tout <= b)] if b < t_end else tout[tout > a]
            odeint_message = ""
            if whole:
                n0, j0 = calls
                try:
                    rows, x_b, info = _odeint_segment(fun, jac, x, a, b, todo, rtol, atol, max_step)
                except _RUN_ENDING:
                    rows, info = None, None
                if rows is not None:
                    stats["nfev"] += int(info["nfe"][-1])
                    stats["njev"] += int(info["nje"][-1])
                    stats["nlu"] += int(info["nje"][-1])  # ODEPACK's prja: one LU after each Jacobian
                    stats["segments"] += 1
                    stats["odeint_segments"] += 1
                    ts.append(todo)
                    xs.append(rows)
                    x = x_b
                    if not np.all(np.isfinite(x)):
                        status, message = "failed", f"the state is not finite at t = {b:.6g} s"
                        break
                    if progress is not None:
                        progress(b)
                    continue
                # odeint did not reach b (its outputs of this segment are lost or partial): the segment
                # again from a, stepped, with the budget it had at a; the attempt's evaluations counted
                if info is not None:
                    odeint_message = str(info["message"])
                stats["nfev"] += calls[0] - n0
                stats["njev"] += calls[1] - j0
                stats["nlu"] += calls[1] - j0
                stats["rerun_segments"] += 1
                budget[0] += calls[0] - n0
            status, message, stop_reason, stop_time, solver, refused = _stepped_segment(
                _SOLVERS[method], fun, x, a, b, todo, ts, xs, rtol, atol, max_step, kw, on_step, max_evaluations,
                odeint_message)
            if solver is not None:
                stats["nfev"] += int(solver.nfev) - refused  # evaluations made
                stats["njev"] += int(solver.njev)
                stats["nlu"] += int(solver.nlu)
                stats["segments"] += 1
            if status != "success":
                break
            x = solver.y
            if not np.all(np.isfinite(x)):
                status, message = "failed", f"the state is not finite at t = {b:.6g} s"
                break
            if progress is not None:
                progress(b)
    if status == "failed" and message.startswith("stopped after") and stats["nfev"] > max_evaluations:
        # the budget ran out in a one-call segment, re-run stepped with the budget it had at its start
        message += (f"; {stats['nfev']} evaluations in all, the segment's first attempt (one odeint call, "
                    f"its trajectory lost) included")
    stats["wall_time_s"] = _time.perf_counter() - wall
    stats["cpu_time_s"] = _time.process_time() - cpu
    stats["rhs_time_s"], stats["jacobian_time_s"] = spent
    return IntegrationResult(np.concatenate(ts), np.concatenate(xs), status, message, stats, stop_reason, stop_time)


def _stepped_segment(solver_class, fun, x, a, b, todo, ts, xs, rtol, atol, max_step, kw, on_step, max_evaluations,
                     odeint_message=""):
    """One segment by SciPy's solver class, stepped here so that a failure keeps every output time up to
    the last completed step (solve_ivp would lose the whole segment); appends blocks of output times
    and rows to ``ts`` and ``xs``.

    Returns ``(status, message, stop_reason, stop_time, solver, refused)`` (``solver`` None if it could
    not be made; ``refused`` 1 if the budget refused a call, which the class counts in its nfev).
    ``odeint_message``: what odeint said of the same segment, the message of an LSODA failure (the
    class itself only says "Unexpected istate in LSODA." and warns with the reason).
    """
    status, message = "success", ""
    stop_reason, stop_time = "", float("nan")
    refused = 0
    k = 0
    solver = None
    try:
        # scipy.integrate.ode's "lsoda: <reason>" on a failure is silenced by integrate's _quiet_solvers: the
        # reason goes in the message
        solver = solver_class(fun, a, x, b, rtol=rtol, atol=atol, max_step=max_step, **kw)
        while solver.status == "running":
            msg = solver.step()
            if solver.status == "failed":
                if solver_class is LSODA:
                    msg = f"LSODA: {odeint_message or _lsoda_reason(solver) or msg}"
                status, message = "failed", f"{msg} (at t = {solver.t:.6g} s)"
                break
            hi = np.searchsorted(todo, solver.t, side="right")
            dense = None
            if on_step is not None and solver.t > solver.t_old:
                dense = solver.dense_output()
                on_step(solver.t_old, solver.t, dense)
            if hi > k:
                dense = solver.dense_output() if dense is None else dense
                ts.append(todo[k:hi])
                xs.append(np.atleast_2d(dense(todo[k:hi]).T))
                k = hi
    except _BudgetExceeded as e:
        status, message = "failed", (f"stopped after {max_evaluations} right-hand-side evaluations "
                                     f"(max_evaluations) at t = {float(e.args[0]):.6g} s")
        refused = 1
    except ValidityLimitReached as e:
        status, message = "stopped", str(e)
        stop_reason = e.reason or type(e).__name__
        stop_time = float(e.t) if e.t is not None else float(solver.t if solver is not None else a)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as e:
        status, message = "failed", f"{type(e).__name__} at t in [{a:.6g}, {b:.6g}] s: {e}"
    return status, message, stop_reason, stop_time, solver, refused


def _lsoda_reason(solver):
    """ODEPACK's reason for the failure of SciPy's LSODA class (its ``ode`` integrator's message for the
    last istate), or "" where that SciPy keeps it elsewhere."""
    integrator = getattr(getattr(solver, "_lsoda_solver", None), "_integrator", None)
    try:
        return str(integrator.messages[integrator.istate])
    except (AttributeError, KeyError, TypeError):
        return ""
