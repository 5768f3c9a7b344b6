"""Benchmark: the same impact cases in OpenSim 4.6 and in headneck, at equal tolerance and at equal
achieved error.

For each case: OpenSim's Manager (Runge-Kutta-Merson, accuracy 1e-6 by default) on the HYOID .osim
with the pulse on a PointActuator and muscles at the same constant excitation after
``equilibrateMuscles``; headneck's ``run_case`` with LSODA at rtol = the accuracy (atol rtol/100).
Both errors are max |q - q_ref| against a converged reference (headneck at rtol 1e-10). Prints the
wall time of each (integration only; headneck's total with the derived outputs in brackets), their
ratio at the same tolerance, then headneck at the first rtol of the ladder accuracy x {1, 1/2, 1/3, 1/5,
1/10, ..., 1/1000} (steps of 1.5-2x) whose error is at most OpenSim's, and the ratio at that equal achieved
error (the issue-18 goal: at least 30), the difference between the two tools (normalized RMS of skull angular
velocity and COM acceleration), where headneck's time goes at equal error (RHS and Jacobian
counts, their unit cost at t = 0, the seconds spent in them and in the solver's own work), and last
both tools' process CPU time at equal error and its ratio (on a machine shared with other jobs the
wall times swing 2-4x within minutes, the CPU times much less), and the same CPU ratio on the coarser
ladder {1, 1/3, 1/10, ...} (steps of 3.2x, the one used up to 2026-12-16), which can pick a rung up to 3x
more accurate than OpenSim and so understates the ratio at equal error. With
``--profile`` also prints headneck's profile at equal error.

    python experiments/benchmark_opensim.py [--cases AC_IVI,ALE_IVI,...] [--accuracy 1e-6] [--profile]
                                            [--osim PATH]

Needs ``opensim`` (the test extra) and the HYOID file in ../shared (or ``--osim``).
"""

import argparse
import contextlib
import cProfile
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

from headneck.io.case import parse_case
from headneck.model import load_model
from headneck.model.oracle import run_case_in_opensim
from headneck.simulation import run_case

REPO = Path(__file__).resolve().parents[1]
OSIM = REPO.parent / "shared" / "reference" / "models" / "myoconverter_Neck6D" / "osim" / "HYOID_1.2_ScaledStrenght_UpdatedInertia.osim"

CASES = {
    "no_impact": ("", 0.1),
    "AC_IVI": ('location = "AC"\ntype = "IVI"\nonset = 0.005', 0.1),
    "ALE_IVI": ('location = "ALE"\ntype = "IVI"\nonset = 0.005', 0.1),
    "AC_HVI": ('location = "AC"\ntype = "HVI"\nonset = 0.005', 0.05),
    "PC_car_60ms": ('location = "PC"\nshape = "half-sine"\nduration = 0.06\npeak_force = 400.0\nonset = 0.005', 0.15),
}


def nrmse(ours, ref):
    return float(np.sqrt(np.mean((ours - ref) ** 2)) / max(np.ptp(ref), 1e-300))


def _unit_costs(case, model, repeat=200):
    """Best-of-5 mean wall time [µs] of one right-hand side and one Jacobian at the initial state."""
    from threadpoolctl import threadpool_limits

    from headneck.simulation import build_system, initial_state

    system = build_system(case, model=model)
    x0 = initial_state(system, case)
    out = []
    with threadpool_limits(limits=1, user_api="blas"):
        for f, n in ((system.rhs, repeat), (system.jacobian, repeat // 10)):
            f(0.0, x0)
            best = np.inf
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(n):
                    f(0.0, x0)
                best = min(best, (time.perf_counter() - t0) / n)
            out.append(best * 1e6)
    return out


#: rtol / accuracy of headneck's runs, loosest first: 1, 2, 3, 5 a decade (steps of 1.5-2x) [-].
LADDER = (1.0, 1 / 2, 1 / 3, 1 / 5, 0.1, 1 / 20, 1 / 30, 1 / 50, 0.01, 1 / 200, 1 / 300, 1 / 500, 0.001)
#: The coarser ladder's rungs (steps of 10^0.5), a subset of LADDER [-].
COARSE = (1.0, 1 / 3, 0.1, 1 / 30, 0.01, 1 / 300, 0.001)


@contextlib.contextmanager
def _quiet_stdout():
    """OpenSim's C++ log lines ([info], [warning]) off the table: file descriptors 1 and 2 to
    /dev/null (a Python exception still propagates, and prints once they are restored)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        for fd, old in zip((1, 2), saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(null)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--accuracy", type=float, default=1e-6, help="OpenSim accuracy and headneck rtol")
    p.add_argument("--profile", action="store_true")
    p.add_argument("--osim", default=str(OSIM), help="the HYOID .osim (default: ../shared/reference/...)")
    p.add_argument("--method", default="LSODA", choices=["LSODA", "BDF", "Radau"], help="headneck's solver")
    args = p.parse_args(argv)
    osim = Path(args.osim)
    if not osim.is_file():
        sys.exit(f"benchmark_opensim: {osim} not found (the reference models live in ../shared)")
    model = load_model("hyoid")
    print(f"{os.cpu_count()} CPUs, load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}; "
          f"OpenSim accuracy {args.accuracy:g}, headneck ({args.method}) rtol {args.accuracy:g} (same tol) and the first of "
          f"{', '.join(f'{args.accuracy * k:.2g}' for k in LADDER)} with err hn <= err OS (equal error)\n"
          "errors are max |q - q_ref| [rad] against headneck at rtol 1e-10; times are integration wall seconds\n"
          "(headneck's with the derived outputs in brackets); where the time goes, at equal error: RHS and\n"
          "Jacobian evaluations, their unit cost at t = 0 [us], the seconds spent in them and in the solver's own work;\n"
          "last, both tools' CPU seconds at equal error and their ratio (the steadier figure on a shared machine),\n"
          "and that ratio on the coarse ladder (first of "
          f"{', '.join(f'{args.accuracy * k:.2g}' for k in COARSE)} with err hn <= err OS)\n")
    print(f"{'case':<13}{'OpenSim s':>10}{'err OS':>9}{'hn s':>8}{'err hn':>9}{'x same':>8}"
          f"{'rtol eq':>9}{'hn s':>8}{'(+out)':>8}{'err hn':>9}{'x equal':>8}"
          f"{'nRMS w':>9}{'nRMS a':>9}{'nfev':>6}{'njev':>6}{'RHS us':>8}{'jac us':>8}{'in RHS':>8}{'in jac':>8}"
          f"{'solver':>8}{'OS cpu':>8}{'hn cpu':>8}{'x cpu':>7}{'coarse':>8}")
    for name in args.cases.split(","):
        impact, t_end = CASES[name]

        def make(rtol, method=args.method):
            return parse_case((f"[impact]\n{impact}\n" if impact else "") + (
                f"[simulation]\nt_end = {t_end}\nrtol = {rtol}\natol = {rtol * 1e-2}\noutput_step = 5e-4\n"
                f"method = \"{method}\"\n"))

        with _quiet_stdout():
            ref = run_case_in_opensim(make(args.accuracy), osim, model.coordinate_names, accuracy=args.accuracy,
                                      output_step=5e-4)
        tight = run_case(make(1e-10, "LSODA"), model=model)

        def at(res, key):
            d = res.datasets[key][0]
            t = res.datasets["/time"][0]
            return np.stack([np.interp(ref.t, t, d[:, k]) for k in range(d.shape[1])], axis=1)

        q_ref = at(tight, "/coordinates/q")
        err_os = np.abs(ref.q - q_ref).max()

        def timed(rtol, profile=False):
            case = make(rtol)
            run_case(case, model=model)  # warm-up: numba dispatch, first-touch allocations
            t0 = time.perf_counter()
            prof = None
            if profile:
                prof = cProfile.Profile()
                res = prof.runcall(run_case, case, model=model)
            else:
                res = run_case(case, model=model)
            total = time.perf_counter() - t0
            return case, res, total, np.abs(at(res, "/coordinates/q") - q_ref).max(), prof

        _, same, _, err_same, _ = timed(args.accuracy)
        runs = []  # (k, case, result, total, err, profile) down the ladder until a coarse rung passes
        for k in LADDER:
            runs.append((k, *timed(args.accuracy * k, args.profile)))
            if runs[-1][4] <= err_os and k in COARSE:
                break
        passed = [r for r in runs if r[4] <= err_os]
        k, case, ours, total, err_hn, prof = passed[0] if passed else runs[-1]
        rtol = args.accuracy * k
        coarse = [r for r in passed if r[0] in COARSE]
        coarse_cpu = coarse[0][2].attrs["solver"]["cpu_time_s"] if coarse else np.nan
        integ_same = same.attrs["solver"]["wall_time_s"]
        integ = ours.attrs["solver"]["wall_time_s"]
        w, a = at(ours, "/head/angular_velocity"), at(ours, "/head/com_linear_acceleration")
        kw = np.argmax(np.ptp(ref.skull_angular_velocity, axis=0))
        ka = np.argmax(np.ptp(ref.skull_com_acceleration, axis=0))
        rhs_us, jac_us = _unit_costs(case, model)
        st = ours.attrs["solver"]
        print(f"{name:<13}{ref.wall_time_s:>10.3f}{err_os:>9.1e}{integ_same:>8.3f}{err_same:>9.1e}"
              f"{ref.wall_time_s / integ_same:>8.1f}{rtol:>9.1e}{integ:>8.3f}{total:>8.3f}{err_hn:>9.1e}"
              f"{ref.wall_time_s / integ:>8.1f}{'' if err_hn <= err_os else '*':1s}"
              f"{nrmse(w[:, kw], ref.skull_angular_velocity[:, kw]):>8.1e}"
              f"{nrmse(a[:, ka], ref.skull_com_acceleration[:, ka]):>9.1e}"
              f"{st['nfev']:>6}{st['njev']:>6}{rhs_us:>8.0f}{jac_us:>8.0f}{st['rhs_time_s']:>8.3f}"
              f"{st['jacobian_time_s']:>8.3f}{integ - st['rhs_time_s'] - st['jacobian_time_s']:>8.3f}"
              f"{ref.cpu_time_s:>8.3f}{st['cpu_time_s']:>8.3f}{ref.cpu_time_s / st['cpu_time_s']:>7.1f}"
              f"{ref.cpu_time_s / coarse_cpu:>8.1f}", flush=True)
        if prof is not None:
            pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    print(f"(* : no rung of the ladder reached OpenSim's error; the last one is shown)\n"
          f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
