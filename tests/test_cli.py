"""The command line: one impact case end to end, and every user mistake as one clear line."""

import json
import subprocess
import sys

import h5py
import pytest

from headneck.cli import main
from headneck.storage import read_trajectory

TINY = """
[impact]
location = "AC"
type = "HVI"
onset = 0.001
[simulation]
t_end = 0.008
output_step = 5e-4
rtol = 1e-4
atol = 1e-6
"""


def _run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_metrics_export(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(TINY)
    out = tmp_path / "out.h5"
    code, stdout, err = _run(capsys, "simulate", case, "-o", out)
    assert code == 0, err
    assert "HIC15" in stdout and "GAMBIT" in stdout
    tr = read_trajectory(out)
    assert tr.status == "success" and tr.time[-1] == pytest.approx(0.008)
    assert "location = \"AC\"" in tr.case_text
    code, stdout, _ = _run(capsys, "metrics", out, "--json")
    assert code == 0
    m = json.loads(stdout)
    assert m["units"]["peak_linear_acceleration_m_s2"] == "m/s^2" and m["values"]["HIC15"] > 0
    # the risk curves beside the criteria: probabilities of the criteria printed above them
    from headneck.metrics.risk import hic15_ais3_nhtsa2008, nij_ais3_nhtsa

    assert m["units"]["P_AIS3+_HIC15_NHTSA2008"] == "probability"
    assert m["values"]["P_AIS3+_HIC15_NHTSA2008"] == pytest.approx(hic15_ais3_nhtsa2008(m["values"]["HIC15"]))
    assert m["values"]["P_AIS3+_Nij_NHTSA"] == pytest.approx(nij_ais3_nhtsa(m["values"]["Nij"]))
    assert m["risk_curves"]["P_AIS3+_Nij_NHTSA"]["criterion"] == "Nij"
    code, stdout, _ = _run(capsys, "export-sto", out, "-o", tmp_path / "sto")
    assert code == 0 and (tmp_path / "sto" / "out_coordinates.sto").is_file()


BAD_CASES = {
    "malformed TOML": ("[simulation\nt_end = 0.1", "TOML"),
    "unknown key": ("[simulation]\nt_end = 0.1\nrtoll = 1e-6", "rtoll"),
    "unknown section": ("[simulations]\nt_end = 0.1", "simulations"),
    "unknown location": ("[impact]\nlocation = \"XX\"\ntype = \"IVI\"\n[simulation]\nt_end = 0.1", "XX"),
    "non-positive duration": ("[impact]\nlocation = \"AC\"\nshape = \"half-sine\"\npeak_force = 100.0\n"
                              "duration = 0.0\n[simulation]\nt_end = 0.1", "duration"),
    "zero direction": ("[impact]\npoint = [0.1, 0.06, 0.0]\ndirection = [0.0, 0.0, 0.0]\ntype = \"IVI\"\n"
                       "[simulation]\nt_end = 0.1", "direction"),
    "NaN": ("[impact]\nlocation = \"AC\"\ntype = \"IVI\"\npeak_force = nan\n[simulation]\nt_end = 0.1", "peak_force"),
    "empty file": ("", "empty"),
}


@pytest.mark.parametrize("what", list(BAD_CASES))
def test_simulate_bad_case_is_one_line_and_no_file(tmp_path, capsys, what):
    text, fragment = BAD_CASES[what]
    case = tmp_path / "case.toml"
    case.write_text(text)
    out = tmp_path / "out.h5"
    code, _, err = _run(capsys, "simulate", case, "-o", out)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("headneck: error:") and fragment in lines[0], err
    assert not out.exists()


def test_force_table_not_increasing(tmp_path, capsys):
    table = tmp_path / "f.csv"
    table.write_text("time,force\n0.0,0.0\n0.002,100.0\n0.001,50.0\n")
    case = tmp_path / "case.toml"
    case.write_text(f"[impact]\nlocation = \"AC\"\ntable = \"{table.name}\"\n[simulation]\nt_end = 0.01\n")
    code, _, err = _run(capsys, "simulate", case, "-o", tmp_path / "o.h5")
    assert code == 2 and "increasing" in err
    assert not (tmp_path / "o.h5").exists()


def test_unwritable_output(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(TINY)
    target = tmp_path / "no" / "such" / "dir" / "out.h5"
    code, _, err = _run(capsys, "simulate", case, "-o", target)
    assert code == 2 and "cannot write" in err
    assert not target.exists()


def test_solver_failure_writes_partial_trajectory(tmp_path, capsys):
    """A run that cannot finish (here: a budget of 30 RHS evaluations) writes what it has, with
    status "failed" and the reason, and exits non-zero."""
    case = tmp_path / "case.toml"
    case.write_text(TINY + "max_evaluations = 30\n")
    out = tmp_path / "out.h5"
    code, _, err = _run(capsys, "simulate", case, "-o", out, "-q")
    assert code == 1 and "failed" in err
    with h5py.File(out) as h5:
        assert h5.attrs["status"] == "failed"
        assert "max_evaluations" in h5.attrs["message"]
        assert h5["time"].shape[0] < 17


#: A short strong push at the anterolateral eccentric location (5 kN, 30 ms): the coupled model
#: turns the upper neck to the C2-C1 bushing's gimbal lock at t = 0.059 s (measured), well before t_end.
GIMBAL_LOCK = """
[impact]
location = "ALE"
shape = "half-sine"
peak_force = 5000.0
duration = 0.03
onset = 0.001
[simulation]
t_end = 0.08
output_step = 1e-3
rtol = 1e-4
atol = 1e-6
"""


def test_a_case_that_leaves_the_models_validity_is_stopped_not_failed(tmp_path, capsys):
    """A run that reaches a bushing's gimbal lock exits 0: its file has status "stopped" with the
    reason and time, the trajectory up to there, and one log line that names it a limit of the
    model's validity, not an error."""
    case = tmp_path / "case.toml"
    case.write_text(GIMBAL_LOCK)
    out = tmp_path / "out.h5"
    code, stdout, err = _run(capsys, "simulate", case, "-o", out, "-q")
    assert code == 0, err
    assert "status stopped" in stdout
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "limit of the model's validity" in lines[0] and "gimbal lock" in lines[0], err
    assert not lines[0].startswith("headneck: error") and "failed" not in lines[0]
    tr = read_trajectory(out)
    assert tr.status == "stopped" and tr.attrs["stop_reason"] == "bushing gimbal lock"
    assert 0.001 < tr.attrs["stop_time"] < 0.08 and tr.time[-1] <= tr.attrs["stop_time"]
    assert f"at t = {tr.attrs['stop_time']:.6g} s" in tr.message


@pytest.mark.parametrize("command", ["simulate", "sweep", "study", "sensitivity"])
def test_help_documents_the_exit_statuses(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 every case succeeded or stopped" in text and "1 some case failed" in text


def test_cli_error_has_no_traceback_in_a_real_process(tmp_path):
    res = subprocess.run([sys.executable, "-m", "headneck", "simulate", str(tmp_path / "missing.toml"), "-o",
                          str(tmp_path / "o.h5")], capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and res.stderr.startswith("headneck: error:")
    assert not (tmp_path / "o.h5").exists()


def test_nij_signs_and_cfc_errors(tmp_path, capsys):
    """Nij is reported from the upper-neck reaction in SAE J211 signs; an output grid too coarse
    for CFC 1000 gives one clear error instead of a traceback."""
    import numpy as np

    from headneck.trajectory_metrics import upper_neck_sae_j211

    # a pure pull of the head downward by the neck (force on the skull along -y) is tension;
    # a moment on the skull about -z (chin toward chest) is flexion
    fz, my = upper_neck_sae_j211(np.array([[0.0, -100.0, 0.0]]), np.array([[0.0, 0.0, -5.0]]))
    assert fz[0] == 100.0 and my[0] == 5.0
    case = tmp_path / "case.toml"
    case.write_text(TINY.replace("output_step = 5e-4", "output_step = 1e-3"))
    out = tmp_path / "out.h5"
    assert _run(capsys, "simulate", case, "-o", out, "-q")[0] == 0
    code, stdout, _ = _run(capsys, "metrics", out)
    assert code == 0 and "Nij" in stdout
    lines = stdout.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("Nij "))
    assert lines[k + 1].strip().startswith("P_AIS3+_Nij_NHTSA")  # the risk right beside its criterion
    code, _, err = _run(capsys, "metrics", out, "--cfc")
    assert code == 2 and "output_step" in err and "Traceback" not in err


@pytest.mark.parametrize("preset", [None, "3"])
def test_the_command_runs_openblas_on_one_thread_unless_told_otherwise(preset):
    """headneck.cli sets OPENBLAS_NUM_THREADS=1 before numpy loads (its BLAS_ENV), so numpy's OpenBLAS
    starts no extra threads; a value the user set is kept."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    code = ("import headneck.cli, os, numpy; from threadpoolctl import threadpool_info; "
            "print(os.environ['OPENBLAS_NUM_THREADS'], "
            "[i['num_threads'] for i in threadpool_info() if i['internal_api'] == 'openblas'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    value, threads = out.split(" ", 1)
    assert value == (preset or "1")
    if preset is None:
        assert threads.strip() == "[1]"


def test_the_program_runs_simulate_with_the_cyclic_collector_paused_and_enables_it_again(monkeypatch):
    """``headneck simulate`` as the program (``main()`` reading ``sys.argv``) runs its case with the cyclic
    garbage collector paused and leaves it enabled after; called with an argument list (a library caller,
    a test) or for another command it keeps the collector as it was (cli.main's docstring)."""
    import gc
    import importlib

    cli_main = importlib.import_module("headneck.cli.main")

    seen = []
    monkeypatch.setattr(cli_main, "_cmd_simulate", lambda args: seen.append(("simulate", gc.isenabled())) or 0)
    monkeypatch.setattr(cli_main, "_cmd_metrics", lambda args: seen.append(("metrics", gc.isenabled())) or 0)
    assert gc.isenabled()
    try:
        for argv in (["headneck", "simulate", "case.toml", "-o", "run.h5"], ["headneck", "metrics", "run.h5"]):
            monkeypatch.setattr(sys, "argv", argv)
            assert cli_main.main() == 0
            assert gc.isenabled()
        assert cli_main.main(["simulate", "case.toml", "-o", "run.h5"]) == 0
    finally:
        gc.unfreeze()  # main() as the program froze this process's objects
        gc.enable()
    assert seen == [("simulate", False), ("metrics", True), ("simulate", True)]


def test_the_paused_collector_resumes_when_numba_compiles():
    """compiled.pause_gc (the program's simulate) lasts until numba compiles a kernel: a compilation makes
    millions of objects of cyclic garbage (a cold cache), a run from the cache does not."""
    import gc

    numba = pytest.importorskip("numba")
    from headneck import compiled

    if not compiled.enabled():  # registers the resume on numba's compile event
        pytest.skip("compiled kernels are off")
    assert gc.isenabled()
    try:
        assert compiled.pause_gc() and not gc.isenabled()
        assert numba.njit(lambda v: v * 3.0 + 1.0)(2.0) == 7.0  # compiled here (no cache)
        assert gc.isenabled()
        gc.disable()  # a collector disabled by someone else is theirs: neither pause_gc nor resume_gc enables it
        assert not compiled.pause_gc()
        compiled.resume_gc()
        assert not gc.isenabled()
    finally:
        gc.enable()
