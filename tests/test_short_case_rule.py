"""The short-case rule of :mod:`headneck.compiled`: ``simulate_file`` (``headneck simulate``) runs a case
too short to pay for numba's set-up on the numpy twins, with the same numbers as the compiled kernels
(to well below the solver's tolerance: the two differ by rounding, which can move a step), says so in
the file (``solver_compiled_kernels``), and ``HEADNECK_NO_NUMBA=0`` turns the rule off."""

import numpy as np
import pytest

from headneck import compiled
from headneck.io.hdf5 import read_trajectory
from headneck.muscles import MuscleSet, muscles_from_records
from headneck.model import load_model
from headneck.simulation.run import simulate_file

pytestmark = pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or HEADNECK_NO_NUMBA is set")

CASE = ('[impact]\nlocation = "AC"\ntype = "IVI"\nonset = 0.0005\n'
        '[simulation]\nt_end = {t_end}\noutput_step = 1e-4\n')


def test_the_rule_is_the_span_and_the_sample_count(monkeypatch):
    monkeypatch.delenv(compiled.ENV, raising=False)
    assert compiled.too_short_to_compile(compiled.SHORT_SPAN, compiled.SHORT_SAMPLES)
    assert not compiled.too_short_to_compile(1.01 * compiled.SHORT_SPAN, 11)
    assert not compiled.too_short_to_compile(0.001, compiled.SHORT_SAMPLES + 1)  # a very fine output step
    monkeypatch.setenv(compiled.ENV, "0")
    assert not compiled.too_short_to_compile(0.001, 11)


def test_numpy_twins_block_turns_the_kernels_off_for_what_is_built_inside():
    recs = load_model("hyoid").muscle_records[:3]
    with compiled.numpy_twins():
        assert not compiled.enabled()
        with compiled.numpy_twins(False):  # inactive: changes nothing
            assert not compiled.enabled()
        inside = MuscleSet(muscles_from_records(recs))
    assert compiled.enabled()
    with compiled.numpy_twins(False):
        assert compiled.enabled()
    assert inside.compiled_tables() is None and MuscleSet(muscles_from_records(recs)).compiled_tables() is not None


def _datasets(path):
    tr = read_trajectory(path)
    return tr, {k: np.asarray(v) for k, v in tr.datasets.items()}


def test_a_short_case_runs_on_the_numpy_twins_with_the_compiled_numbers(tmp_path, monkeypatch):
    case = tmp_path / "short.toml"
    case.write_text(CASE.format(t_end=0.002))
    monkeypatch.delenv(compiled.ENV, raising=False)
    simulate_file(case, tmp_path / "rule.h5")
    monkeypatch.setenv(compiled.ENV, "0")  # the rule off: the compiled kernels
    simulate_file(case, tmp_path / "compiled.h5")
    tr_rule, rule = _datasets(tmp_path / "rule.h5")
    tr_comp, comp = _datasets(tmp_path / "compiled.h5")
    assert not tr_rule.solver["compiled_kernels"]
    assert tr_comp.solver["compiled_kernels"]
    assert rule.keys() == comp.keys()
    for k, a in comp.items():
        if a.dtype.kind != "f" or not a.size:
            continue
        scale = float(np.abs(a).max())
        np.testing.assert_allclose(rule[k], a, rtol=0, atol=1e-8 * scale, err_msg=k)
    assert np.abs(comp["/neck/upper_force"]).max() > 10.0  # the impact has begun: not a comparison of rest states


def test_a_longer_case_keeps_the_compiled_kernels(tmp_path, monkeypatch):
    case = tmp_path / "longer.toml"
    case.write_text(CASE.format(t_end=2 * compiled.SHORT_SPAN))
    monkeypatch.delenv(compiled.ENV, raising=False)
    simulate_file(case, tmp_path / "longer.h5")
    assert read_trajectory(tmp_path / "longer.h5").solver["compiled_kernels"]


def test_simulate_prints_a_short_case_s_criteria_on_the_numpy_twins_too(tmp_path, monkeypatch, capsys):
    """``headneck simulate`` (not -q) prints the criteria on the kernels the case ran on: after a short case's
    numpy twins its NIC filter takes the Python recursion, not the compiled one (whose first call would pay
    numba's set-up, ~0.3 s, results/benchmark/startup.txt); a longer case's criteria stay compiled."""
    from headneck.cli.main import main
    from headneck.metrics import filters

    used = []
    real = filters.biquad_kernel
    monkeypatch.setattr(filters, "biquad_kernel", lambda: used.append(compiled.enabled()) or real())
    monkeypatch.delenv(compiled.ENV, raising=False)
    for t_end, expect in ((0.002, False), (2 * compiled.SHORT_SPAN, True)):
        case = tmp_path / f"c{t_end}.toml"
        case.write_text(CASE.format(t_end=t_end))
        used.clear()
        assert main(["simulate", str(case), "-o", str(tmp_path / f"c{t_end}.h5")]) == 0
        assert "HIC" in capsys.readouterr().out
        assert used and set(used) == {expect}, (t_end, used)
