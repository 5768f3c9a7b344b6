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
  kernel from numba's cache (``jacobian_kernel``: 35-50 ms before :mod:`headneck.kernel_loading`, ~1-6 ms with
  it), which LSODA's 1 ms run never needs (it starts
  non-stiff: no Jacobian in 1 ms) and the full case loads at its first Jacobian: with it every fixed cost of the
  process is in the start-up;
- and the 1 ms case as a user runs it (the short-case rule of :mod:`headneck.compiled` runs it on the numpy
  twins, without numba's one-time set-up, ~0.3-0.6 s, which the difference then charges to the case);

and prints the medians, the differences (the case's cost to a user beyond starting the command) and
OpenSim's integration time over them, in wall time and in CPU time (each child's user + system time from
``os.wait4``; OpenSim's integration CPU as its run reports it): on a machine shared with other jobs the CPU
figures are the steadier ones (a process that waits for a core is not charged for the wait), on a quiet one the
two agree (``headneck simulate`` runs one thread of work: the command sets one BLAS thread,
``headneck.cli.BLAS_ENV``, and starts no worker). Not a test: the numbers depend on the machine; the ratios are
what to compare.

    python experiments/benchmark_process.py [--repeat 3] [--pairs 0] [--cases PC_car_60ms,AC_IVI] [--osim PATH]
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

import numpy as np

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


def timed(command, env):
    """``(wall, cpu)`` [s] of one run of ``command``: its wall time and its user + system CPU time (the
    child's own, ``os.wait4``); its output discarded, a failure stops the benchmark."""
    t0 = time.perf_counter()
    child = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    elapsed = time.perf_counter() - t0
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        raise subprocess.CalledProcessError(child.returncode, command)
    return elapsed, usage.ru_utime + usage.ru_stime


def _phase_cpu(path):
    """The integration's and the derived outputs' CPU [s] that the ``headneck simulate`` process which wrote the
    HDF5 file ``path`` measured itself (its ``run_cpu_*`` attributes)."""
    import h5py

    with h5py.File(path, "r") as f:  # nan for a file of a headneck before these attributes (2026-12-17)
        return float(f.attrs.get("run_cpu_integrate_s", np.nan) + f.attrs.get("run_cpu_outputs_s", np.nan))


def _write_difference(full, short, tmp, repeat=5):
    """The CPU [s] of writing the HDF5 file of the case file ``full`` less that of ``short`` (each run here once,
    warm; the best of ``repeat`` writes of each)."""
    from headneck.io.case import load_case
    from headneck.io.hdf5 import write_trajectory
    from headneck.simulation.run import run_case, to_storage

    best = []
    for path in (full, short):
        result = run_case(load_case(path))
        storage = to_storage(result)
        times = []
        for _ in range(repeat):
            c0 = time.process_time()
            write_trajectory(tmp / "write.h5", storage, attrs=dict(result.attrs))
            times.append(time.process_time() - c0)
        best.append(min(times))
    return best[0] - best[1]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--pairs", type=int, default=0,
                   help="more (full, 1 ms) process pairs beyond --repeat, without OpenSim, BDF or rule runs: the "
                        "paired and phase figures get their precision from the number of pairs")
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
          f"{args.repeat} alternated runs" + (f" ({args.repeat + args.pairs} of the full and 1 ms processes)" if args.pairs else "")
          + f"; headneck at {'rtol = the accuracy' if args.same_tol else 'its equal-error rtol'}; "
          "seconds, wall | CPU\n")
    print(f"{'':<22}{'OpenSim':>14}{'simulate':>14}{'1 ms':>14}{'case':>14}{'x OpenSim':>14}{'CPU x, paired':>19}"
          f"{'1 ms BDF':>21}{'1 ms rule':>21}{'phases':>14}")
    print(f"{'case':<13}{'rtol':>9}" + f"{'wall':>7}{'cpu':>7}" * 5 + f"{'':>19}"
          + f"{'cpu':>7}{'x wall':>7}{'x cpu':>7}" * 2 + f"{'cpu':>7}{'x cpu':>7}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name in names:
            rtol = args.accuracy if args.same_tol else EQUAL_ERROR_RTOL[name]
            files = {"full": (None, None), "short": (0.001, None), "bdf": (0.001, "BDF"), "rule": (0.001, None)}
            paths = {}
            for kind, (t_end, method) in files.items():
                paths[kind] = tmp / f"{name}_{kind}.toml"
                paths[kind].write_text(case_text(name, rtol, t_end=t_end, method=method))
            os_case = parse_case(case_text(name, args.accuracy))
            compiled = {**env, "HEADNECK_NO_NUMBA": "0"}  # the short-case rule off: the kernels the full case loads
            envs = {"full": env, "short": compiled, "bdf": compiled, "rule": env}
            run = {k: [str(paths[k]), "-o", str(tmp / f"{k}.h5"), "-q"] for k in files}
            timed(headneck + run["full"], env)  # numba's cache, the page cache
            wall = {k: [] for k in ("os", *files)}
            cpu = {k: [] for k in wall}
            phases = {"full": [], "short": []}
            for _ in range(args.repeat):
                with _quiet_stdout():
                    ref = run_case_in_opensim(os_case, osim, model.coordinate_names, accuracy=args.accuracy,
                                              output_step=5e-4)
                wall["os"].append(ref.wall_time_s)
                cpu["os"].append(ref.cpu_time_s)
                for kind in (files if len(wall["os"]) % 2 else list(files)[::-1]):  # each order half the time
                    w, c = timed(headneck + run[kind], envs[kind])
                    wall[kind].append(w)
                    cpu[kind].append(c)
                    if kind in ("full", "short"):
                        phases[kind].append(_phase_cpu(tmp / f"{kind}.h5"))
            for i in range(args.pairs):
                for kind in ("full", "short") if i % 2 else ("short", "full"):
                    w, c = timed(headneck + run[kind], envs[kind])
                    wall[kind].append(w)
                    cpu[kind].append(c)
                    phases[kind].append(_phase_cpu(tmp / f"{kind}.h5"))
            mw = {k: statistics.median(v) for k, v in wall.items()}
            mc = {k: statistics.median(v) for k, v in cpu.items()}
            ratio = lambda o, d: f"{o / d:.1f}" if d > 0 else "n/a"  # noqa: E731  (timing noise can exceed d; nan)
            # paired: each run's full process less the 1 ms process run beside it (drifts of the machine's speed
            # over the minutes cancel), its median and quartiles, and OpenSim's median CPU over them
            paired = sorted(f - s for f, s in zip(cpu["full"], cpu["short"]))
            q1, q2, q3 = statistics.quantiles(paired, n=4) if len(paired) > 1 else paired * 3
            spread = f"{ratio(mc['os'], q2)} ({ratio(mc['os'], q3)}-{ratio(mc['os'], q1)})"
            # the same from the processes' own phase timers: the integration's and outputs' CPU (the phases whose
            # work depends on the case; imports, model, numba's set-up and exit are the same work in both), paired,
            # plus the HDF5 write's size-dependent CPU (measured here, warm)
            in_process = statistics.median(f - s for f, s in zip(phases["full"], phases["short"]))
            in_process += _write_difference(paths["full"], paths["short"], tmp)
            row = (f"{name:<13}{rtol:>9.1e}{mw['os']:>7.3f}{mc['os']:>7.3f}{mw['full']:>7.3f}{mc['full']:>7.3f}"
                   f"{mw['short']:>7.3f}{mc['short']:>7.3f}{mw['full'] - mw['short']:>7.3f}{mc['full'] - mc['short']:>7.3f}"
                   f"{ratio(mw['os'], mw['full'] - mw['short']):>7}{ratio(mc['os'], mc['full'] - mc['short']):>7}"
                   f"{spread:>19}"
                   + "".join(f"{mc[k]:>7.3f}{ratio(mw['os'], mw['full'] - mw[k]):>7}{ratio(mc['os'], mc['full'] - mc[k]):>7}"
                             for k in ("bdf", "rule"))
                   + f"{in_process:>7.3f}{ratio(mc['os'], in_process):>7}")
            rows.append(row)
            print(row, flush=True)
    print("\ncase: the simulate process's median less the 1 ms process's (compiled kernels); x OpenSim: OpenSim's\n"
          "median integration time over it, in wall and in CPU time; CPU x, paired: OpenSim's median CPU over the median\n"
          "of the runs' paired differences (each full process less the 1 ms process beside it; the two in either\n"
          "order, alternately), in brackets over their upper and lower quartiles; 1 ms BDF: that process's CPU median and the ratios against it (the\n"
          "Jacobian's kernel loaded too, as every fixed cost of the full case); 1 ms rule: the same for the 1 ms process\n"
          "as a user runs it (numpy twins, no numba set-up); phases: the case's CPU from the two processes' own phase\n"
          "timers (the HDF5 attributes run_cpu_integrate_s + run_cpu_outputs_s, full less 1 ms, paired, median) plus\n"
          "the HDF5 write's extra CPU for the full case's file (measured in this process, warm, best of 5), and\n"
          "OpenSim's median CPU over it: the same difference without the start-up's own run-to-run spread\n"
          f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return rows


if __name__ == "__main__":
    main()
