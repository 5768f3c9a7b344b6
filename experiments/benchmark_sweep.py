"""Sweep benchmarks: the whole study (63 + 6 cases) against one 150 ms OpenSim case run in the same
process, and the throughput and storage of a sampled sweep (process pool, optionally Dask). Prints
wall times, the study's ratio to the OpenSim case (the issue-18 goal: at most 3), cases per second
and bytes per case (no assertions).

    python experiments/benchmark_sweep.py                       # study x 2 workers, 1000-case sweep
    python experiments/benchmark_sweep.py --study-workers 1 2 --dask
    python experiments/benchmark_sweep.py --study-workers --sampled-n 4 --t-end 0.01 --workers 1   (smoke)

The OpenSim case is experiments/benchmark_opensim.py's PC_car_60ms (150 ms, a 60 ms 400 N
half-sine at PC), OpenSim 4.6's Manager at accuracy 1e-6, timed before the study (skipped when
``opensim`` or the HYOID .osim is missing; ``--osim`` gives its path). The sampled sweep is
data/studies/sampled_example.toml with n and t_end replaced (``--t-end`` shortens every case),
keeping the criteria only unless ``--keep`` says otherwise; the study's report accounts its claims with
``results/sensitivity/claims`` when present, as ``headneck study -o results/study`` does; bytes per case are the case files' and
the summary's sizes on disk. Outputs go to a temporary directory unless ``--out`` is given.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import tomllib
from pathlib import Path

import headneck.cli  # noqa: F401  (first: the headneck command's BLAS threads, headneck.cli.BLAS_ENV, before numpy loads)
from headneck.studies.design import parse_design
from headneck.studies.runner import run_sweep
from headneck.studies.study import run_study

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "data" / "studies" / "sampled_example.toml"
SENSITIVITY = REPO / "results" / "sensitivity" / "claims"  # the run results/study's report accounts for
OSIM = (REPO.parent / "shared" / "reference" / "models" / "myoconverter_Neck6D" / "osim"
        / "HYOID_1.2_ScaledStrenght_UpdatedInertia.osim")


def sampled_design(n, t_end, output_step):
    """The example sampled design with ``n`` cases and the given simulation length [s]."""
    text = EXAMPLE.read_text()
    data = tomllib.loads(text)
    text = text.replace(f"n = {data['design']['n']}", f"n = {n}", 1)
    overrides = {"simulation": {"t_end": t_end, "output_step": min(output_step, t_end)}}
    return parse_design(text, source=str(EXAMPLE), base_dir=EXAMPLE.parent, overrides=overrides)


def opensim_case_seconds(osim):
    """Wall time [s] of OpenSim on benchmark_opensim.py's 150 ms PC_car_60ms case (None without OpenSim)."""
    try:
        import opensim  # noqa: F401
    except ImportError:
        return None
    if not Path(osim).is_file():
        return None
    from benchmark_opensim import CASES, _quiet_stdout

    from headneck.io.case import parse_case
    from headneck.model import load_model
    from headneck.model.oracle import run_case_in_opensim

    impact, t_end = CASES["PC_car_60ms"]
    case = parse_case(f"[impact]\n{impact}\n[simulation]\nt_end = {t_end}\nrtol = 1e-6\natol = 1e-8\n"
                      f"output_step = 5e-4\n")
    with _quiet_stdout():
        ref = run_case_in_opensim(case, osim, load_model("hyoid").coordinate_names, accuracy=1e-6, output_step=5e-4)
    return ref.wall_time_s


_PHASES = ("parse", "model", "build", "initial_state", "integrate", "outputs", "metrics", "write")


def print_breakdown(res, begin):
    """Where a study's time went: the run's phases in this process, each case phase summed over the
    workers (worker seconds), the integration split into the solver's RHS, Jacobian and the rest
    (LSODA's stepping, its LU factorizations, Python), per worker and per impact type; ``begin`` is
    the epoch time [s] the study started."""
    outcomes = [o for rep in (res.validation, res.paper) for o in rep.outcomes.values()]
    t = res.timings
    print(f"  in this process: designs {t.get('designs', 0):.2f} s, cases (pool start-up, cases, summaries) "
          f"{t.get('cases', 0):.2f} s, tables/figures/report {t.get('outputs', 0):.2f} s")
    if not outcomes:
        return
    total = {k: sum(o.get("timings", {}).get(k, 0.0) for o in outcomes) for k in _PHASES}
    case_wall = sum(o["wall_time_s"] for o in outcomes)
    rhs = sum(o.get("solver", {}).get("rhs_time_s", 0.0) for o in outcomes)
    jac = sum(o.get("solver", {}).get("jacobian_time_s", 0.0) for o in outcomes)
    print(f"  cases, worker seconds: {case_wall:.2f} in all; " + ", ".join(
        f"{k} {v:.2f}" for k, v in total.items()) + f", other {case_wall - sum(total.values()):.2f}")
    print(f"  integration {total['integrate']:.2f} = RHS {rhs:.2f} + Jacobian {jac:.2f} + "
          f"LSODA's stepping and the rest {total['integrate'] - rhs - jac:.2f}")
    by_pid = {}
    for o in outcomes:
        by_pid.setdefault(o["pid"], []).append(o)
    for pid, os_ in sorted(by_pid.items()):
        first = min(o["started"] for o in os_) - begin
        last = max(o["started"] + o["wall_time_s"] for o in os_) - begin
        busy = sum(o["wall_time_s"] for o in os_)
        print(f"  worker {pid}: {len(os_)} cases, first started at {first:.2f} s, last finished at "
              f"{last:.2f} s, busy {busy:.2f} s ({busy / max(last - first, 1e-9) * 100:.0f} % of that span)")
    by_type = {}
    for rep in (res.validation, res.paper):
        for c in rep.design.cases:
            o = rep.outcomes.get(c.case_id)
            if o is not None:
                label = f"{rep.design.name}:{dict(c.factors).get('impact_type', '-')}"
                by_type.setdefault(label, []).append(o)
    for label, os_ in by_type.items():
        n = len(os_)
        mean = {k: sum(o.get("timings", {}).get(k, 0.0) for o in os_) / n for k in ("integrate", "outputs", "write")}
        nfev = sum(o.get("solver", {}).get("nfev", 0) for o in os_) / n
        njev = sum(o.get("solver", {}).get("njev", 0) for o in os_) / n
        print(f"  {label}: {n} cases, mean {sum(o['wall_time_s'] for o in os_) / n:.3f} s a case (integration "
              f"{mean['integrate']:.3f}, outputs {mean['outputs']:.3f}, write {mean['write']:.3f}; "
              f"{nfev:.0f} RHS, {njev:.0f} Jacobians)")


def _bytes(directory):
    return sum(p.stat().st_size for p in Path(directory).rglob("*") if p.is_file())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study-workers", type=int, nargs="*", default=[2],
                   help="worker counts for the whole study (empty: skip the study)")
    p.add_argument("--quick-study", action="store_true", help="time the --quick study instead of the full one")
    p.add_argument("--sampled-n", type=int, default=1000, help="cases in the sampled sweep (0: skip)")
    p.add_argument("--t-end", type=float, default=0.1, help="simulated time per sampled case [s]")
    p.add_argument("--output-step", type=float, default=1e-4, help="output step of the sampled cases [s]")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="workers of the sampled sweep")
    p.add_argument("--dask", action="store_true", help="also run the sampled sweep on a local Dask cluster")
    p.add_argument("--no-dask", dest="dask", action="store_false", help="no Dask run (the default)")
    p.add_argument("--keep", default="criteria", help="what the sampled sweep's case files keep "
                   "(trajectory, criteria, or comma-separated dataset names)")
    p.add_argument("--osim", default=str(OSIM), help="the HYOID .osim for the OpenSim case")
    p.add_argument("--sensitivity", default=str(SENSITIVITY) if (SENSITIVITY / "design.toml").is_file() else None,
                   help="the sensitivity run the study's report accounts claims with, as `headneck study -o "
                        "results/study` does (default results/sensitivity/claims when present; 'none': without)")
    p.add_argument("--out", default=None, help="output directory (default: a temporary one)")
    args = p.parse_args(argv)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="headneck-bench-"))
    print(f"outputs under {root}; {os.cpu_count()} CPUs; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    opensim_s = opensim_case_seconds(args.osim) if args.study_workers else None
    if opensim_s is not None:
        print(f"OpenSim 4.6, one 150 ms case (PC_car_60ms, accuracy 1e-6), before the study: {opensim_s:.2f} s")
    walls = []
    for n in args.study_workers:
        t0, begin = time.perf_counter(), time.time()
        sens = None if args.sensitivity in (None, "none") else args.sensitivity
        res = run_study(root / f"study_w{n}", workers=n, quick=args.quick_study, resume=False, progress=False,
                        sensitivity=sens)
        wall = time.perf_counter() - t0
        cases = len(res.paper.design) + len(res.validation.design)
        walls.append(wall)
        print(f"study ({'quick' if args.quick_study else 'full'}), {n} worker(s): {cases} cases in {wall:.1f} s "
              f"({wall / cases:.2f} s/case, {cases / wall:.3f} cases/s), {len(res.paper.failed) + len(res.validation.failed)} failed")
        print_breakdown(res, begin)
    if opensim_s is not None:  # the machine's speed drifts: OpenSim again after the study, the ratio to the mean
        after = opensim_case_seconds(args.osim)
        mean = 0.5 * (opensim_s + after)
        print(f"OpenSim case after the study: {after:.2f} s; study / OpenSim case (mean {mean:.2f} s): "
              + ", ".join(f"{w / mean:.2f}x" for w in walls))

    if args.sampled_n > 0:
        design = sampled_design(args.sampled_n, args.t_end, args.output_step)
        keep = args.keep if args.keep in ("trajectory", "criteria") else args.keep.split(",")
        backends = [("process pool", {})]
        if args.dask:
            backends.append(("dask LocalCluster", {"dask": "local"}))
        for label, kw in backends:
            t0 = time.perf_counter()
            out = root / f"sampled_{label.split()[0]}"
            rep = run_sweep(design, out, workers=args.workers, resume=False, progress=False, keep=keep, **kw)
            wall = time.perf_counter() - t0
            n = len(design)
            print(f"sampled sweep, {label}, {args.workers} worker(s), keep {args.keep}: {n} cases of "
                  f"{args.t_end * 1e3:g} ms at {1 / args.output_step:g} Hz in {wall:.1f} s = {n / wall:.3f} cases/s "
                  f"({len(rep.failed)} failed); {_bytes(out / 'cases') / n / 1e3:.1f} kB per case file, "
                  f"{_bytes(out) / n / 1e3:.1f} kB per case with the summary and design")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
