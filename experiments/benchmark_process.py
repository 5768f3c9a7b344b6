"""Whole-process benchmark: ``headneck simulate`` of each impact case as a user runs it, less its start-up,
against OpenSim 4.6's integration of the same case (the issue-18 goal: at least 30x).

For each case of experiments/benchmark_opensim.py (the same impacts and simulated spans; OpenSim's
Runge-Kutta-Merson at accuracy 1e-6, its integration wall time as that benchmark reports it), runs
alternately, ``--repeat`` times each, in fresh processes:

- ``headneck simulate CASE -o OUT -q`` of the case at headneck's equal-error rtol (the rung of
  benchmark_opensim's ladder whose error first reached OpenSim's, ``EQUAL_ERROR_RTOL``, as printed in
  ``results/benchmark/opensim.txt``; ``--same-tol`` runs it at OpenSim's accuracy instead), output every
  0.5 ms as in that benchmark, writing its HDF5 file;
- the same command on the case shortened to 1 ms (its impact's onset at 0.5 ms, as benchmark_startup.py's), the
  process's start-up: imports, numba's set-up and the kernels' cache loads, the model, the file; with the
  compiled kernels (``HEADNECK_NO_NUMBA=0``) as the full case has them, so that the difference is the case's
  integration, outputs and file;
- the 1 ms case with SciPy's BDF (compiled kernels): it also evaluates the Jacobian, so it loads the Jacobian's
  kernel from numba's cache (``jacobian_kernel``, 35-50 ms), which LSODA's 1 ms run never needs (it starts
  non-stiff: no Jacobian in 1 ms) and the full case loads at its first Jacobian: with it every fixed cost of the
  process is in the start-up;
- and the 1 ms case as a user runs it (the short-case rule of :mod:`headneck.compiled` runs it on the numpy
  twins, without numba's one-time set-up, ~0.3-0.6 s, which the difference then charges to the case);

and prints the medians, the differences (the case's cost to a user beyond starting the command) and
OpenSim's integration time over them. The ``headneck`` command's own process settings apply (one BLAS thread,
``headneck.cli.BLAS_ENV``). Not a test: the numbers depend on the machine; the ratios are what to compare.

    python experiments/benchmark_process.py [--repeat 3] [--cases PC_car_60ms,AC_IVI] [--osim PATH]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchmark_opensim import CASES, OSIM, _quiet_stdout  # noqa: E402  (the same cases, OpenSim quietly)

#: headneck's rtol at equal achieved error per case [-]: the first rung of benchmark_opensim.py's ladder whose
#: max |q - q_ref| is at most OpenSim's at accuracy 1e-6 (results/benchmark/opensim.txt, 2026-12-17 06:01-06:02 UTC,
#: the same rung in both rounds and at 264e094)
EQUAL_ERROR_RTOL = {"no_impact": 5e-9, "AC_IVI": 5e-8, "ALE_IVI": 2e-7, "AC_HVI": 1e-7, "PC_car_60ms": 3.3e-7}


def case_text(name, rtol, t_end=None, method=None):
    """The TOML of benchmark_opensim.py's case ``name`` at ``rtol`` (atol = rtol / 100), output every 0.5 ms;
    shortened to ``t_end`` [s] with the impact's onset at 0.5 ms (an onset must come before the end)."""
    impact, span = CASES[name]
    if t_end is not None:
        impact = impact.replace("onset = 0.005", "onset = 0.0005")
    return ((f"[impact]\n{impact}\n" if impact else "")
            + f"[simulation]\nt_end = {t_end if t_end is not None else span}\nrtol = {rtol}\natol = {rtol * 1e-2}\n"
              "output_step = 5e-4\n" + (f'method = "{method}"\n' if method else ""))


def wall(command, env):
    """Wall time [s] of one run of ``command`` (its output discarded; a failure stops the benchmark)."""
    t0 = time.perf_counter()
    subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--accuracy", type=float, default=1e-6, help="OpenSim's accuracy [-]")
    p.add_argument("--same-tol", action="store_true", help="headneck at rtol = OpenSim's accuracy")
    p.add_argument("--osim", default=str(OSIM), help="the HYOID .osim (default: ../shared/reference/...)")
    args = p.parse_args(argv)
    osim = Path(args.osim)
    if not osim.is_file():
        sys.exit(f"benchmark_process: {osim} not found (the reference models live in ../shared)")
    from headneck.io.case import parse_case
    from headneck.model import load_model
    from headneck.model.oracle import run_case_in_opensim

    names = list(CASES) if args.cases == "all" else args.cases.split(",")
    model = load_model("hyoid")
    env = dict(os.environ)
    headneck = [sys.executable, "-m", "headneck.cli", "simulate"]
    print(f"{os.cpu_count()} CPUs, load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}; median of "
          f"{args.repeat} alternated runs; headneck at {'rtol = the accuracy' if args.same_tol else 'its equal-error rtol'}; "
          "wall seconds\n")
    print(f"{'case':<13}{'rtol':>9}{'OpenSim':>9}{'simulate':>10}{'1 ms':>8}{'case':>8}{'x OpenSim':>11}"
          f"{'(range)':>14}{'1 ms BDF':>10}{'x (BDF)':>9}{'1 ms rule':>11}{'x (rule)':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in names:
            rtol = args.accuracy if args.same_tol else EQUAL_ERROR_RTOL[name]
            full, short = tmp / f"{name}.toml", tmp / f"{name}_1ms.toml"
            full.write_text(case_text(name, rtol))
            short.write_text(case_text(name, rtol, t_end=0.001))
            bdf = tmp / f"{name}_1ms_bdf.toml"
            bdf.write_text(case_text(name, rtol, t_end=0.001, method="BDF"))
            os_case = parse_case(case_text(name, args.accuracy))
            runs = {"os": [], "full": [], "short": [], "bdf": [], "rule": []}
            compiled = {**env, "HEADNECK_NO_NUMBA": "0"}  # the short-case rule off: the kernels the full case loads
            wall(headneck + [str(full), "-o", str(tmp / "warm.h5"), "-q"], env)  # numba's cache, the page cache
            for _ in range(args.repeat):
                with _quiet_stdout():
                    ref = run_case_in_opensim(os_case, osim, model.coordinate_names, accuracy=args.accuracy,
                                              output_step=5e-4)
                runs["os"].append(ref.wall_time_s)
                runs["full"].append(wall(headneck + [str(full), "-o", str(tmp / "full.h5"), "-q"], env))
                runs["short"].append(wall(headneck + [str(short), "-o", str(tmp / "short.h5"), "-q"], compiled))
                runs["bdf"].append(wall(headneck + [str(bdf), "-o", str(tmp / "bdf.h5"), "-q"], compiled))
                runs["rule"].append(wall(headneck + [str(short), "-o", str(tmp / "rule.h5"), "-q"], env))
            med = {k: statistics.median(v) for k, v in runs.items()}
            net = med["full"] - med["short"]
            pairs = [o / (f - s) for o, f, s in zip(runs["os"], runs["full"], runs["short"]) if f > s]
            ratio = lambda d: f"{med['os'] / d:.1f}" if d > 0 else "n/a"  # noqa: E731  (timing noise can exceed d)
            spread = f"{min(pairs):.1f}-{max(pairs):.1f}" if pairs else "n/a"
            print(f"{name:<13}{rtol:>9.1e}{med['os']:>9.3f}{med['full']:>10.3f}{med['short']:>8.3f}{net:>8.3f}"
                  f"{ratio(net):>11}{spread:>14}{med['bdf']:>10.3f}{ratio(med['full'] - med['bdf']):>9}"
                  f"{med['rule']:>11.3f}{ratio(med['full'] - med['rule']):>10}", flush=True)
    print("\ncase: the simulate process's median less the 1 ms process's (compiled kernels); x OpenSim: OpenSim's\n"
          "median integration time over it; (range): the same ratio run by run (each OpenSim run with the processes\n"
          "after it); 1 ms BDF, x (BDF): the 1 ms process with BDF (the Jacobian's kernel loaded too) and the ratio\n"
          "with it; 1 ms rule, x (rule): the 1 ms process as a user runs it (numpy twins) and the ratio with it\n"
          f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
