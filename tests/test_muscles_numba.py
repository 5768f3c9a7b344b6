"""The compiled (numba) Millard2012 muscle set gives the numbers of the numpy path.

Reference: the numpy implementation of the same model, run live in each test (built with
``HEADNECK_NO_NUMBA=1``, or called as ``Millard2012._evaluate_numpy``); that path is itself
checked against OpenSim 4.6 in tests/test_muscles_millard.py, which now runs through the
compiled kernel by default. States cover the whole range: fibers below the minimum length
(clamped), beyond the active force-length domain (extrapolated), slack and stretched
tendons, fast shortening and lengthening, activations outside [minimum_activation, 1].

Tolerance 1e-12 relative: the kernel repeats the numpy arithmetic operation for operation
(the Hermite start and each row's stopping rule of the Newton solve), so it agrees bit for bit except
where the C library's ``asin`` (numba) and numpy's vectorized one (SVML on AVX-512
machines) differ by one ulp in the pennation angle, which moves the outputs of that state
by up to ~1e-13 relative (measured). Given equal inputs, the Bézier and damped-velocity
solves are checked bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba is optional; without it the numpy path is the only one")

import headneck  # noqa: E402
from headneck.muscles import MuscleEvaluation, MuscleSet, muscles_from_records  # noqa: E402
from headneck.compiled import enabled  # noqa: E402
from headneck.muscles import _numba  # noqa: E402

#: the tests whose subject is the compiled kernel (against the numpy path): skipped when it is off
compiled_only = pytest.mark.skipif(not enabled(), reason="the compiled muscle kernel is the subject: numba is not "
                                   "installed or HEADNECK_NO_NUMBA is set (the numpy path is the only one)")
FIELDS = [f.name for f in dataclasses.fields(MuscleEvaluation)]
RTOL = 1e-12


@pytest.fixture(scope="module")
def hyoid_muscles():
    try:
        recs = headneck.load_model("hyoid").muscle_records
    except Exception as exc:  # the model tables are generated from ../shared
        pytest.skip(f"HYOID model not available: {exc}")
    return muscles_from_records(recs)


def _pair(muscles, monkeypatch):
    """(compiled set, numpy-only set) of the same muscles."""
    fast = MuscleSet(muscles)
    monkeypatch.setenv("HEADNECK_NO_NUMBA", "1")
    slow = MuscleSet(muscles)
    monkeypatch.delenv("HEADNECK_NO_NUMBA")
    assert fast.compiled_tables() is not None and slow.compiled_tables() is None
    return fast, slow


def _random_states(ms, rng):
    """One random state per muscle across the whole range (see the module docstring)."""
    n = ms.n
    lo, lts = ms.optimal_fiber_length, ms.tendon_slack_length
    lm = lo * rng.uniform(0.2, 2.2, n)
    lmc = np.maximum(lm, ms.minimum_fiber_length)
    cos = np.sqrt(1.0 - np.minimum(ms.parallelogram_height / lmc, ms.sin_maximum_pennation_angle) ** 2)
    lmt = lmc * cos + lts * rng.uniform(0.95, 1.10, n)
    if rng.uniform() < 0.3:  # some states far from equilibrium: slack or very stretched
        lmt = lmt * rng.uniform(0.8, 1.2, n)
    vmt = rng.uniform(-1.0, 1.0, n) * ms.velocity_scale * rng.choice([0.05, 0.5, 1.5])
    a = rng.uniform(-0.1, 1.1, n)
    return lmt, vmt, a, lm


def _assert_same(r_fast, r_slow, where):
    for name in FIELDS:
        x, y = getattr(r_fast, name), getattr(r_slow, name)
        if y is None:
            assert x is None, (where, name)
            continue
        assert x.shape == y.shape and x.dtype == y.dtype, (where, name)
        if x.dtype == bool:
            np.testing.assert_array_equal(x, y, err_msg=f"{where} {name}")
        else:
            scale = np.max(np.abs(y)) if y.size else 0.0
            np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * scale, err_msg=f"{where} {name}")


@compiled_only
@pytest.mark.parametrize("damping, tendon", [
    (0.1, "compliant"),  # the HYOID case
    (0.0, "compliant"),  # undamped: the inverse force-velocity curve
    ("mixed", "compliant"),
    (0.1, "rigid"),
])
def test_kernel_matches_numpy_on_hyoid(hyoid_muscles, monkeypatch, damping, tendon):
    """72 HYOID muscles x 40 random states, values and the eight partial derivatives."""
    if damping == "mixed":
        muscles = [dataclasses.replace(m, fiber_damping=0.1 if i % 3 else 0.0, tendon=tendon)
                   for i, m in enumerate(hyoid_muscles)]
    else:
        muscles = [dataclasses.replace(m, fiber_damping=damping, tendon=tendon) for m in hyoid_muscles]
    fast, slow = _pair(muscles, monkeypatch)
    rng = np.random.default_rng(11)
    seen = {"clamped": 0, "extrapolated": 0, "slack": 0, "a_clamped": 0}
    for k in range(40):
        lmt, vmt, a, lm = _random_states(fast, rng)
        lm_arg = lm if tendon == "compliant" else None
        for der in (False, True):
            r_fast = fast.evaluate(lmt, vmt, a, lm_arg, derivatives=der)
            r_slow = slow.evaluate(lmt, vmt, a, lm_arg, derivatives=der)
            _assert_same(r_fast, r_slow, f"state {k} derivatives={der}")
        seen["clamped"] += int(np.sum(r_slow.fiber_state_clamped))
        seen["extrapolated"] += int(np.sum(r_slow.normalized_fiber_length > 1.8123))
        seen["slack"] += int(np.sum(r_slow.tendon_length < fast.tendon_slack_length))
        seen["a_clamped"] += int(np.sum((a < fast.minimum_activation) | (a > 1.0)))
    assert all(v > 0 for v in seen.values()), seen  # every special region was exercised


@compiled_only
def test_kernel_matches_numpy_near_equilibrium(hyoid_muscles, monkeypatch):
    """The integrator's usual states: fibers near static equilibrium at moderate speeds."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    rng = np.random.default_rng(5)
    lo, lts = fast.optimal_fiber_length, fast.tendon_slack_length
    for k in range(20):
        lmt = np.sqrt((lo * rng.uniform(0.8, 1.2, fast.n)) ** 2 - fast.parallelogram_height ** 2) \
            + lts * rng.uniform(1.0, 1.04, fast.n)
        a = rng.uniform(0.01, 1.0, fast.n)
        lm = slow.equilibrium_fiber_length(lmt, a) * (1.0 + rng.uniform(-0.01, 0.01, fast.n))
        vmt = rng.uniform(-0.2, 0.2, fast.n)
        for der in (False, True):
            _assert_same(fast.evaluate(lmt, vmt, a, lm, derivatives=der),
                         slow.evaluate(lmt, vmt, a, lm, derivatives=der), f"state {k}")


@compiled_only
def test_scalar_arguments_broadcast_as_numpy(hyoid_muscles, monkeypatch):
    """Scalars (e.g. a zero path speed) are accepted like the numpy path does."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    lmt = fast.slack_length * 1.02
    lm = fast.optimal_fiber_length
    _assert_same(fast.evaluate(lmt, 0.0, 0.3, lm, derivatives=True),
                 slow.evaluate(lmt, 0.0, 0.3, lm, derivatives=True), "scalars")
    with pytest.raises(ValueError, match="fiber_length"):
        fast.evaluate(lmt, 0.0, 0.3, None)


@compiled_only
def test_activation_rate_matches_numpy(hyoid_muscles, monkeypatch):
    """Eq. (3) rate and its derivative, rising and falling, inside and outside the clamps."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    rng = np.random.default_rng(2)
    for _ in range(50):
        u = rng.uniform(-0.2, 1.2, fast.n)
        a = rng.uniform(-0.2, 1.2, fast.n)
        for x, y in zip(fast.activation_rate(u, a), slow.activation_rate(u, a)):
            np.testing.assert_array_equal(x, y)
    for x, y in zip(fast.activation_rate(0.5, a), slow.activation_rate(0.5, a)):
        np.testing.assert_array_equal(x, y)


def test_output_layout_matches_muscle_evaluation():
    """The kernel's output rows are MuscleEvaluation's fields in order (clamp flag apart)."""
    assert list(_numba.OUTPUT_FIELDS) == [f for f in FIELDS if f != "fiber_state_clamped"]
    assert FIELDS[_numba.N_VALUES] == "fiber_state_clamped"


def test_other_families_keep_their_implementation(hyoid_muscles):
    """Thelen2003 and DeGroote2016 sets do not use the Millard2012 kernel."""
    recs = headneck.load_model("hyoid").muscle_records
    for family in ("thelen2003", "degroote2016"):
        ms = MuscleSet(muscles_from_records(recs, family=family))
        assert ms.compiled_tables() is None
        lmt, a = ms.slack_length * 1.02, np.full(ms.n, 0.3)
        r = ms.evaluate(lmt, np.zeros(ms.n), a, ms.equilibrium_fiber_length(lmt, a))
        assert isinstance(r, MuscleEvaluation)


@compiled_only
def test_curve_solve_is_bit_identical(hyoid_muscles):
    """Given the same abscissae, the kernel's joint Bézier solve returns exactly the numpy
    path's values and slopes (``BezierCurveSet.evaluate_together``), inside, at and beyond
    the curve domains, where the numpy loop runs to its iteration cap."""
    ms = MuscleSet(hyoid_muscles)
    coef, breaks, ends, index, _ = ms.compiled_tables()[2:]
    rng = np.random.default_rng(7)
    n = ms.n
    for k in range(30):
        lmn = rng.uniform(0.2, 2.2, n)
        tln = rng.uniform(0.97, 1.08, n)
        if k % 3 == 0:  # breakpoints and domain ends exactly
            lmn[: n // 2] = rng.choice(ms.active_force_length_curves.xbreak.ravel(), n // 2)
            tln[: n // 2] = rng.choice(ms.tendon_force_length_curves.xbreak.ravel(), n // 2)
        ref = ms.active_force_length_curves.evaluate_together([(ms.active_force_length_curves, lmn), (ms.fiber_force_length_curves, lmn), (ms.tendon_force_length_curves, tln)])
        cids = np.concatenate([np.arange(n), n + np.arange(n), 2 * n + np.arange(n)])
        x = np.concatenate([lmn, lmn, tln])
        y, dy = np.empty(3 * n), np.empty(3 * n)
        _numba._curves(cids, x, 3 * n, coef, breaks, ends, index, y, dy)
        np.testing.assert_array_equal(y, np.concatenate([r[0] for r in ref]))
        np.testing.assert_array_equal(dy, np.concatenate([r[1] for r in ref]))


@compiled_only
def test_damped_velocity_solve_is_bit_identical(hyoid_muscles):
    """Given the same A, beta, c, the kernel's damped fiber-velocity root equals
    ``Millard2012._solve_damped_velocity`` exactly, including roots on the linear extensions."""
    ms = MuscleSet(hyoid_muscles)
    coef, breaks, ends, index, _ = ms.compiled_tables()[2:]
    rng = np.random.default_rng(8)
    n = ms.n
    for k in range(30):
        A = rng.uniform(0.0, 1.0, n) * (rng.uniform(size=n) > 0.1)
        c = rng.uniform(-2.5, 1.0, n) * (3.0 if k % 5 == 0 else 1.0)  # some roots beyond |v| = 1
        beta = ms.fiber_damping
        ref = ms.backend._solve_damped_velocity(A, beta, c)
        out = [np.empty(n) for _ in range(3)]
        _numba._damped_velocity(n, A, beta, c, coef, breaks, ends, index, *out)
        for x, y in zip(out, ref):
            np.testing.assert_array_equal(x, y)


@compiled_only
def test_hermite_start_is_bit_identical(hyoid_muscles):
    """The compiled Newton starts (``_numba_bezier._hermite``) equal ``_bezier.hermite_start`` bit for
    bit, on the HYOID curves' segments at random abscissae and where the start falls back to the linear
    interpolation (a non-increasing sample pair, a zero or NaN slope)."""
    from headneck.muscles import _numba_bezier
    from headneck.muscles.curves import _bezier

    ms = MuscleSet(hyoid_muscles)
    coef = ms.compiled_tables()[2]
    rng = np.random.default_rng(12)
    m = 400
    f = rng.integers(0, coef.shape[0], m)
    j = rng.integers(0, _bezier._SAMPLES - 1, m)
    xs = coef[f, 12:12 + _bezier._SAMPLES]
    xi = xs[np.arange(m), j] + rng.uniform(-0.1, 1.1, m) * (xs[np.arange(m), j + 1] - xs[np.arange(m), j])
    gc = coef[f, :6].copy()
    gc[:, 0] -= xi
    g_lo, g_hi = xs[np.arange(m), j] - xi, xs[np.arange(m), j + 1] - xi
    g_hi[:20] = g_lo[:20]  # no increase: the linear start
    gc[20:40, 1:] = 0.0  # zero slope: 1 / 0 in the Hermite terms
    gc[40:50, 2] = np.nan
    ref = _bezier.hermite_start(gc, j, g_lo, g_hi)
    out = [np.empty(m) for _ in range(3)]
    _numba_bezier._hermite(np.ascontiguousarray(gc.T), j, g_lo, g_hi, *out, m)
    for x, y in zip(out, ref):
        np.testing.assert_array_equal(x, y)
    assert np.all((ref[0] >= ref[1]) | np.isnan(ref[0])) and np.all((ref[0] <= ref[2]) | np.isnan(ref[0]))


def test_curve_roots_at_machine_precision(hyoid_muscles):
    """Each row's own stopping rule leaves the curve inverses at machine precision: the roots of x(u) = x
    (numpy path) against roots bisected to adjacent floating-point numbers, on the three fiber and tendon
    curves inside their Bézier domains and at their ends."""
    from headneck.muscles.curves import _bezier

    ms = MuscleSet(hyoid_muscles, compiled=False).backend
    rng = np.random.default_rng(13)
    for curves in (ms.active_force_length_curves, ms.fiber_force_length_curves, ms.tendon_force_length_curves):
        x = curves.x0 + rng.uniform(0.0, 1.0, curves.n) * (curves.x1 - curves.x0)
        x[:4] = curves.x0[:4]
        x[4:8] = curves.x1[4:8]
        prep = curves._prepare(x, None)
        g = prep[7]
        u = _bezier.solve_monotone_quintic(g, prep[8])
        lo, hi = np.zeros(len(u)), np.ones(len(u))
        for _ in range(200):  # bisection on the sign of g, to the last bit
            mid = 0.5 * (lo + hi)
            neg = _bezier._horner(g, mid)[0] < 0.0
            lo, hi = np.where(neg, mid, lo), np.where(neg, hi, mid)
        np.testing.assert_allclose(u, 0.5 * (lo + hi), rtol=0, atol=4e-15)


@compiled_only
def test_read_only_and_strided_inputs(hyoid_muscles, monkeypatch):
    """Read-only (broadcast) and strided inputs give the numpy path's numbers too."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    n = fast.n
    lmt = np.repeat(fast.slack_length * 1.02, 2)[::2]  # strided view
    a = np.broadcast_to(np.float64(0.3), (n,))  # read-only
    lm = fast.optimal_fiber_length
    _assert_same(fast.evaluate(lmt, a * 0.0, a, lm, derivatives=True),
                 slow.evaluate(lmt, a * 0.0, a, lm, derivatives=True), "views")


@compiled_only
def test_bracket_bisection_equals_counting(hyoid_muscles):
    """Finding the bracketing sample pair by bisection (used where the tables' samples are
    non-decreasing) gives exactly the outputs of counting the samples, as numpy does."""
    ms = MuscleSet([dataclasses.replace(m, fiber_damping=0.1 if i % 2 else 0.0)
                    for i, m in enumerate(hyoid_muscles)])
    coef, breaks, ends, index, params = ms.compiled_tables()[2:]
    assert index[:, 2].all()  # every x-sample row is non-decreasing for these curves
    counting = index.copy()
    counting[:, 2:4] = 0
    rng = np.random.default_rng(4)
    for _ in range(20):
        lmt, vmt, a, lm = _random_states(ms, rng)
        args = (lmt, vmt, a, lm, True, True, True)
        out_b, cl_b = _numba.evaluate_millard(*args, coef, breaks, ends, index, params)
        out_c, cl_c = _numba.evaluate_millard(*args, coef, breaks, ends, counting, params)
        np.testing.assert_array_equal(out_b, out_c)
        np.testing.assert_array_equal(cl_b, cl_c)


@compiled_only
def test_muscle_set_pickles(hyoid_muscles, monkeypatch):
    """A set pickles (e.g. to a worker process) and evaluates the same after unpickling,
    with the kernels or, when they are disabled where it is unpickled, with numpy."""
    import pickle

    fast, slow = _pair(hyoid_muscles, monkeypatch)
    lmt, a = fast.slack_length * 1.02, np.full(fast.n, 0.3)
    lm = fast.optimal_fiber_length
    ref = slow.evaluate(lmt, 0.0, a, lm, derivatives=True)
    back = pickle.loads(pickle.dumps(fast))
    assert back.compiled_tables() is not None
    _assert_same(back.evaluate(lmt, 0.0, a, lm, derivatives=True), ref, "unpickled")
    back = pickle.loads(pickle.dumps(slow))  # built without the kernels, unpickled with them
    assert back.compiled_tables() is not None
    _assert_same(back.evaluate(lmt, 0.0, a, lm, derivatives=True), ref, "unpickled, tables rebuilt")
    monkeypatch.setenv("HEADNECK_NO_NUMBA", "1")
    back = pickle.loads(pickle.dumps(fast))
    assert back.compiled_tables() is None
    _assert_same(back.evaluate(lmt, 0.0, a, lm, derivatives=True), ref, "unpickled, numpy")


@compiled_only
def test_tendon_force_from_the_states_matches_the_full_evaluation(hyoid_muscles, monkeypatch):
    """The derived outputs' shortcut (``tendon_force_millard``: pennation, tendon length and the tendon
    curve only) against the numpy path's full evaluation, on the random states of the kernel test
    (slack and stretched tendons, clamped fibers): tendon force and fiber length to 1e-12."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    rng = np.random.default_rng(23)
    ft, lm_out = np.empty(fast.n), np.empty(fast.n)
    slack = 0
    for k in range(40):
        lmt, vmt, a, lm = _random_states(fast, rng)
        ref = slow.evaluate(lmt, vmt, a, lm)
        _numba.tendon_force_millard(lmt, lm, *fast.compiled_tables()[2:], ft, lm_out)
        np.testing.assert_allclose(ft, ref.tendon_force, rtol=RTOL, atol=RTOL * np.abs(ref.tendon_force).max(),
                                   err_msg=f"state {k}")
        np.testing.assert_array_equal(lm_out, ref.fiber_length, err_msg=f"state {k}")
        slack += int(np.sum(ref.tendon_force == 0.0))
    assert slack > 0  # slack tendons (the curve's flat left extrapolation) were exercised


@compiled_only
def test_tendon_force_from_the_states_equals_the_kernel_bit_for_bit(hyoid_muscles):
    """Each Bézier row stops on its own, so the tendon curve solved without the fiber curves
    (``tendon_force_millard``) gives ``evaluate_millard``'s tendon force and fiber length exactly."""
    ms = MuscleSet(hyoid_muscles)
    tables = ms.compiled_tables()
    rng = np.random.default_rng(24)
    ft, lm_out = np.empty(ms.n), np.empty(ms.n)
    for k in range(40):
        lmt, vmt, a, lm = _random_states(ms, rng)
        out, _ = _numba.evaluate_millard(lmt, vmt, a, lm, True, tables[1], False, *tables[2:])
        _numba.tendon_force_millard(lmt, lm, *tables[2:], ft, lm_out)
        np.testing.assert_array_equal(ft, out[0], err_msg=f"state {k}")
        np.testing.assert_array_equal(lm_out, out[3], err_msg=f"state {k}")


@compiled_only
def test_a_nan_mtu_length_gives_nan_forces_on_both_paths(hyoid_muscles, monkeypatch):
    """A NaN MTU length of one compliant muscle: its tendon force and fiber velocity are NaN on the compiled and
    on the numpy path (the bracketed Bézier solve returns a finite parameter for a NaN abscissa, which gave a
    finite force), the other muscles' values unchanged and the paths' the same."""
    fast, slow = _pair(hyoid_muscles, monkeypatch)
    lmt, vmt, a, lm = _random_states(fast, np.random.default_rng(5))
    lmt[0] = np.nan
    r_fast, r_slow = fast.evaluate(lmt, vmt, a, lm), slow.evaluate(lmt, vmt, a, lm)
    for r in (r_fast, r_slow):
        assert np.isnan(r.tendon_force[0]) and np.isnan(r.fiber_velocity[0])
        assert np.isfinite(r.tendon_force[1:]).all() and np.isfinite(r.fiber_velocity[1:]).all()
    lmt[0] = fast.tendon_slack_length[0] + lm[0]
    clean = fast.evaluate(lmt, vmt, a, lm)
    np.testing.assert_array_equal(r_fast.tendon_force[1:], clean.tendon_force[1:])
    np.testing.assert_allclose(r_fast.tendon_force[1:], r_slow.tendon_force[1:], rtol=RTOL)


@compiled_only
@pytest.mark.parametrize("varied", [False, True], ids=["hyoid", "varied_tendon_curves"])
def test_tendon_lanes_equal_the_per_muscle_tendon_forces_bit_for_bit(hyoid_muscles, varied):
    """The derived outputs' tendon forces with the muscles as SIMD lanes (``block_tendon_lanes``) against the
    per-muscle reference (``block_tendon_forces``) over a sequence of samples carrying the warm starts: smooth
    runs of the random states (warm roots on one segment, segment changes, slack and stretched tendons, fibers
    below the minimum and past the largest pennation) broken every 60 samples by a jump to a new random state
    (cold starts), and a NaN MTU length: tendon force and fiber length bit for bit at every sample. HYOID's
    muscles share one tendon curve; with ``varied`` every 7th muscle has its own (strain at one normalized force
    0.033-0.10 instead of 0.049), so a lane reading another muscle's curve data fails (review 4 F4)."""
    import dataclasses

    from headneck.dynamics._compiled_tendon import block_tendon_forces, block_tendon_lanes, tendon_lanes_workspace
    from headneck.muscles.curves.millard2012 import TendonForceLength

    muscles = list(hyoid_muscles)
    if varied:
        for k in range(0, len(muscles), 7):
            curve = TendonForceLength(strain_at_one_norm_force=0.033 + 0.0067 * (k // 7))
            muscles[k] = dataclasses.replace(muscles[k], tendon_force_length_curve=curve)
    ms = MuscleSet(muscles)
    coef, breaks, ends, index, P = ms.compiled_tables()[2:]
    n = ms.n
    rng = np.random.default_rng(31)
    rows = []
    for run in range(8):
        lmt, _, _, lm = _random_states(ms, rng)
        phase = rng.uniform(0.0, 2.0 * np.pi, (2, n))
        k = np.arange(60)[:, None]
        rows.append((lmt * (1.0 + 0.04 * np.sin(0.05 * k + phase[0])), lm * (1.0 + 0.2 * np.sin(0.07 * k + phase[1]))))
    lmt_s = np.concatenate([r[0] for r in rows])
    lm_s = np.concatenate([r[1] for r in rows])
    lmt_s[100, 3] = np.nan
    work, seg_prev = np.empty((6, n)), np.full(n, -1, np.int64)
    ws = tendon_lanes_workspace(P, ends, breaks, index, n)
    ft0, lm0, ft1, lm1 = (np.empty(n) for _ in range(4))
    inside = 0
    for c in range(len(lmt_s)):
        block_tendon_forces(lmt_s[c], lm_s[c], coef, breaks, ends, index, P, ft0, lm0, work, seg_prev)
        block_tendon_lanes(lmt_s[c], lm_s[c], coef, breaks, ends, index, ft1, lm1, ws)
        np.testing.assert_array_equal(ft1, ft0, err_msg=f"sample {c}")
        np.testing.assert_array_equal(lm1, lm0, err_msg=f"sample {c}")
        inside += int(np.sum(seg_prev >= 0))
    assert 0 < inside < n * len(lmt_s)  # roots solved, and linear extensions taken
