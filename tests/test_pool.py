"""The reusable worker pool (headneck.studies.pool) and several designs in one run (run_sweeps): the
cases of both designs on one pool, the costliest first, each design's summary as run_sweep writes it;
results in order from WorkerPool.map; a study's figures drawn on the pool equal those drawn here."""

from __future__ import annotations

import os
import shutil
import signal
import textwrap

import pytest

from headneck.studies.design import parse_design
from headneck.studies.pool import WorkerPool
from headneck.studies.report import write_study_outputs
from headneck.studies.runner import _outcome, case_cost, run_sweeps
from headneck.studies.summary import read_summary


def _design(name, types, t_end):
    return parse_design(textwrap.dedent(f"""
        [design]
        kind = "factorial"
        name = "{name}"
        [factors]
        impact_type = {types!r}
        [base.impact]
        location = "AC"
        [base.simulation]
        t_end = {t_end}
        output_step = 1e-3
        """).replace("'", '"'))


def _pretend(task):
    """A case outcome without simulating (the order and the bookkeeping are under test here)."""
    return _outcome(task, "success", "", {"peak": case_cost(task.case_text)}, {"peak": "s"})


def _square(x):
    if x == 3:
        raise ValueError("three is refused")
    return x * x


def test_two_designs_run_on_one_pool_costliest_first(tmp_path):
    a = _design("a", ["HVI", "LVI"], 0.02)   # costs 0.025 and 0.095 (span + pulse) [s]
    b = _design("b", ["HVI", "IVI"], 0.05)   # 0.055 and 0.063
    seen = []
    with WorkerPool(1) as pool:  # one worker: the outcomes come back in the order handed out
        rep_a, rep_b = run_sweeps([(a, tmp_path / "a"), (b, tmp_path / "b")], pool=pool, progress=False,
                                  worker_function=_pretend, on_outcome=lambda t, o: seen.append(t.out_path))
        assert pool.size == 1
    assert [p.split("/")[-3] + ":" + p.split("/")[-1] for p in seen] == [
        "a:LVI.h5", "b:IVI.h5", "b:HVI.h5", "a:HVI.h5"]
    # the reports list the cases in each design's order (the hand-out order is the list above)
    assert rep_a.computed == ["HVI", "LVI"] and rep_b.computed == ["HVI", "IVI"]
    for rep, design in ((rep_a, a), (rep_b, b)):  # each summary in its design's order, with its criteria
        rows = read_summary(rep.out_dir)
        assert [r["case_id"] for r in rows] == [c.case_id for c in design.cases]
        assert [float(r["peak"]) for r in rows] == [case_cost(c.case_text) for c in design.cases]
        assert set(rep.outcomes) == set(rep.computed)


def test_map_keeps_the_order_and_a_failing_job_raises_its_own_error(tmp_path):
    with WorkerPool(2) as pool:
        assert pool.map(_square, [1, 2, 4, 5]) == [1, 4, 16, 25]
        assert pool.reruns == 0
        with pytest.raises(ValueError, match="three is refused"):  # re-run here: the original exception
            pool.map(_square, [2, 3])
        assert pool.reruns == 1
        assert pool.map(_square, [6]) == [36]  # the pool still works
    assert pool.size == 0


def _die_on_seven(x):
    if x == 7:
        os.kill(os.getpid(), signal.SIGKILL)  # as a crash in compiled code or the OOM killer would
    return x * x


def _die_on_big(job):
    if len(job[1]) > 100:
        os.kill(os.getpid(), signal.SIGKILL)
    return len(job[1])


def test_a_killed_job_is_named_in_a_message_of_bounded_length():
    """A figure job's arguments hold every case's values: the message names the job by a shortened repr
    (its function, its path), not tens of kB of it."""
    from headneck.errors import HeadneckError

    big = ("fig04.png", [{"case_id": f"C{i}", "a_m_s2": float(i)} for i in range(500)])
    with WorkerPool(2) as pool:
        with pytest.raises(HeadneckError, match=r"_die_on_big\(\('fig04.png', \[") as info:
            pool.map(_die_on_big, [("fig05.png", []), big])
    assert len(str(info.value)) < 400 and "died (exit code -9)" in str(info.value)


def test_a_job_that_kills_its_worker_is_not_run_again_here():
    """Re-running it in this process could kill this process too (a study's figure jobs run here
    after the summaries): one HeadneckError names the job and the worker's exit code instead, after
    the other jobs finished; the pool still works."""
    from headneck.errors import HeadneckError

    with WorkerPool(2) as pool:
        with pytest.raises(HeadneckError, match=r"_die_on_seven\(7\): worker process \d+ died \(exit code -9\)"):
            pool.map(_die_on_seven, [1, 7, 3])
        assert pool.reruns == 0
        assert pool.map(_die_on_seven, [2, 3]) == [4, 9]


def test_a_worker_killed_while_idle_is_replaced_before_the_next_map():
    with WorkerPool(2) as pool:
        assert pool.map(_square, [1, 2, 4, 5]) == [1, 4, 16, 25]
        victim = pool._workers[0].proc
        os.kill(victim.pid, signal.SIGKILL)  # dies between two sweeps, e.g. the cases and the figures
        victim.join()
        assert pool.map(_square, [5, 6, 7, 8]) == [25, 36, 49, 64]
        assert pool.reruns == 0 and pool.size == 2  # every job ran on a worker, the dead one replaced
        assert victim not in [w.proc for w in pool._workers]
        broken = pool._workers[1]
        broken.conn.close()  # alive, but its pipe fails on send: the item goes to a fresh worker
        assert pool.map(_square, [9, 10]) == [81, 100]
        assert pool.reruns == 0 and broken not in pool._workers and not broken.proc.is_alive()


def test_figures_drawn_on_the_pool_equal_those_drawn_here(tmp_path):
    from headneck.studies.study import run_study

    here = tmp_path / "here"
    run_study(here, quick=True, workers=0, progress=False)
    there = tmp_path / "there"
    shutil.copytree(here, there)
    for png in (there / "figures").glob("*.png"):
        png.unlink()
    with WorkerPool(2) as pool:
        pool.map(_square, [1, 2])  # started: the figures go to the workers
        write_study_outputs(there, pool=pool)
        assert pool.reruns == 0  # every figure drawn by a worker
    names = sorted(p.name for p in (here / "figures").glob("*.png"))
    assert len(names) == 10 and names == sorted(p.name for p in (there / "figures").glob("*.png"))
    for name in names:
        assert (here / "figures" / name).read_bytes() == (there / "figures" / name).read_bytes()


@pytest.mark.filterwarnings("ignore:No artists with labels")  # no case files copied: an empty time-history figure
def test_the_claim_accounting_on_the_pool_gives_the_same_report(tmp_path, monkeypatch):
    """The accounting computed here, computed on a worker (a copy of the run, an empty cache) and read back
    from the cache the first computation left: the same report."""
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    sensitivity = repo / "results" / "sensitivity" / "claims"
    if not (sensitivity / "design.toml").is_file() or not (repo / "results" / "study" / "REPORT.md").is_file():
        pytest.skip("needs the committed results/study and results/sensitivity/claims")
    runs = {}
    for label in ("here", "pool"):  # the two files the accounting reads, each in its own run directory
        runs[label] = tmp_path / f"run_{label}"
        runs[label].mkdir()
        for name in ("design.toml", "summary.csv"):
            shutil.copy(sensitivity / name, runs[label] / name)
    runs["cached"] = runs["here"]
    reports = {}
    for label in ("here", "pool", "cached"):
        out = tmp_path / label
        monkeypatch.setenv("HEADNECK_CACHE_DIR", str(tmp_path / ("cache_pool" if label == "pool" else "cache")))
        for sub in ("paper63", "validation"):
            shutil.copytree(repo / "results" / "study" / sub, out / sub, ignore=shutil.ignore_patterns("cases"))
        if label != "pool":
            write_study_outputs(out, git_commit="0" * 40, sensitivity=runs[label])
        else:
            with WorkerPool(2) as pool:
                write_study_outputs(out, git_commit="0" * 40, sensitivity=runs[label], pool=pool)
                assert pool.size == 2 and pool.reruns == 0
        reports[label] = (out / "REPORT.md").read_text().replace(str(out), "<out>").replace(str(runs[label]), "<run>")
    assert "What moves each claim" in reports["here"] and reports["pool"] == reports["here"] == reports["cached"]
    assert len(list((tmp_path / "cache_pool").glob("*.json"))) == 1  # the worker stored what it computed
    assert not (runs["here"] / ".cache").exists() and not (runs["pool"] / ".cache").exists()


def _finish_reversed(task):
    """Stopped and failed outcomes, the later cases of the design first (they finish first here)."""
    import time as _time

    from headneck.studies.runner import case_cost

    _time.sleep(0.4 if task.case_id.endswith("HVI") else 0.0)
    status = {"LVI": "stopped", "IVI": "failed", "HVI": "stopped"}[task.case_id.rsplit("_", 1)[-1]]
    return _outcome(task, status, f"{status} on purpose", {"peak": case_cost(task.case_text)}, {"peak": "s"})


def test_the_reports_list_cases_in_the_designs_order_whatever_order_they_finish_in(tmp_path):
    """study.json and a sensitivity run's run.json are written from these dicts: their content must not
    depend on which worker finished first."""
    design = _design("order", ["HVI", "IVI", "LVI"], 0.004)
    (rep,) = run_sweeps([(design, tmp_path / "o")], workers=2, worker_function=_finish_reversed, progress=False)
    ids = [c.case_id for c in design.cases]
    assert list(rep.stopped) == [c for c in ids if not c.endswith("IVI")]
    assert list(rep.failed) == [c for c in ids if c.endswith("IVI")]
    assert rep.computed == ids


def _unflushed(x):
    import sys

    sys.stdout.write(f"job {x} wrote this")  # no newline, no flush: in the worker's buffer until it exits
    return x


def test_a_stopped_worker_exits_0_with_its_output_flushed(capfd, monkeypatch):
    """Workers end at once on the stop message (no interpreter teardown), their buffered output written."""
    monkeypatch.delenv("PYTHONUNBUFFERED", raising=False)  # the worker's stdout buffered, as by default
    with WorkerPool(1) as pool:
        assert pool.map(_unflushed, [5]) == [5]
        proc = pool._workers[0].proc
    assert proc.exitcode == 0
    assert "job 5 wrote this" in capfd.readouterr().out


class _Recorder:
    """A pool that runs the jobs here, in the order handed to it, and records that order."""

    n_workers = 2

    def __init__(self):
        self.items = []

    def renew(self):
        return False

    def map(self, function, items, meanwhile=None):
        self.items = list(items)
        self.meanwhile = meanwhile
        if meanwhile is not None:
            meanwhile()
        return [function(item) for item in self.items]


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_the_output_jobs_go_out_costliest_first_and_the_files_come_back_in_the_reports_order(tmp_path):
    from headneck.studies.figures import draw_figure, figure_cost
    from headneck.studies.report import _ACCOUNTING_COST
    from headneck.studies.study import run_study

    out = tmp_path / "s"
    run_study(out, quick=True, workers=0, progress=False)
    here = [p.name for p in write_study_outputs(out) if p.suffix == ".png"]
    pool = _Recorder()
    files = write_study_outputs(out, pool=pool)
    costs = [figure_cost(args[0]) if function is draw_figure else _ACCOUNTING_COST for function, args in pool.items]
    assert len(costs) == 8 and costs == sorted(costs, reverse=True) and costs[0] > costs[-1]  # Figs. 9-11 one job
    assert [p.name for p in files if p.suffix == ".png"] == here == sorted(here)  # fig04 ... fig13


def test_a_figure_is_rendered_once_and_its_file_is_that_of_its_margins_and_savefig(tmp_path):
    """figures._save places the axes at its figure kind's fixed margins (no layout engine: with
    tight_layout's, savefig rendered and encoded the figure twice): one render, the same bytes. The figure
    comes from figures._figure (no pyplot) at the dpi it is saved at."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from headneck.studies.figures import _DPI, _MARGINS, _PNG, _figure, _save

    def figure():
        fig, axes = _figure(1, 2, (6, 3))
        for ax in axes:
            ax.bar([0, 1, 2], [3.0, 1.0, 2.0], label="bars")
            ax.set_ylabel("NIC [m²/s²]")
            ax.legend()
        fig.suptitle("two panels")
        return fig

    fig = figure()
    assert fig.dpi == _DPI and isinstance(fig.canvas, FigureCanvasAgg)
    fig.subplots_adjust(**_MARGINS["validation"])
    fig.savefig(tmp_path / "plain.png", dpi=_DPI, pil_kwargs=_PNG)
    renders = []
    draw = FigureCanvasAgg.draw

    def counted(canvas):
        renders.append(canvas)
        return draw(canvas)

    FigureCanvasAgg.draw = counted
    try:
        _save(figure(), tmp_path / "once.png", "validation")
    finally:
        FigureCanvasAgg.draw = draw
    assert len(renders) == 1
    assert (tmp_path / "once.png").read_bytes() == (tmp_path / "plain.png").read_bytes()


def test_map_runs_this_processs_share_once_while_the_first_jobs_are_on_the_workers():
    """WorkerPool.map(meanwhile=...): the callable runs once in this process after every worker got a job
    and before any result is read (with no items, once all the same); the results are map's as without it;
    an exception from it comes out of map and leaves the pool usable."""
    with WorkerPool(2) as pool:
        seen = []

        def share():
            seen.append([w.task is not None for w in pool._workers])

        assert pool.map(_square, [1, 2, 4, 5, 6], meanwhile=share) == [1, 4, 16, 25, 36]
        assert seen == [[True, True]]
        ran = []
        assert pool.map(_square, [], meanwhile=lambda: ran.append(1)) == [] and ran == [1]  # no jobs: still once

        def fails():
            raise RuntimeError("this process's share failed")

        with pytest.raises(RuntimeError, match="share failed"):
            pool.map(_square, [1, 2, 4], meanwhile=fails)
        assert pool.map(_square, [7, 8]) == [49, 64]


# --------------------------------------------------------------------------------------------
# How the workers start: fork where safe, spawn otherwise (headneck.studies.pool's docstring)
# --------------------------------------------------------------------------------------------

_MARK = "as imported"  # set to another value in this process below: a forked worker sees it, a spawned one not


def _mark(_):
    return _MARK


def _blas_threads(_):
    from threadpoolctl import threadpool_info

    return sorted({d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"})


def _fork_available():
    import multiprocessing as mp
    import sys

    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


needs_fork = pytest.mark.skipif(not _fork_available(), reason="fork is used on Linux only")


@needs_fork
@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_each_start_method_runs_jobs_and_handles_a_raising_and_a_killed_worker(start, monkeypatch):
    """The same pool behaviour both ways: results in order, a raising job re-run here with its own
    exception, a killed worker's job named in a HeadneckError, a worker killed while idle replaced;
    what a forked worker inherits (this module's state as changed here) a spawned one does not."""
    from headneck.errors import HeadneckError

    monkeypatch.setitem(globals(), "_MARK", "changed here")
    with WorkerPool(2, start=start) as pool:
        assert pool.map(_mark, [0, 1]) == (["changed here"] * 2 if start == "fork" else ["as imported"] * 2)
        assert pool.methods == [start, start]
        assert pool.map(_blas_threads, [0]) == [[1]]  # one BLAS thread in a worker, forked or spawned
        with pytest.raises(ValueError, match="three is refused"):
            pool.map(_square, [2, 3])
        with pytest.raises(HeadneckError, match=r"_die_on_seven\(7\): worker process \d+ died \(exit code -9\)"):
            pool.map(_die_on_seven, [1, 7, 3])
        os.kill(pool._workers[0].proc.pid, signal.SIGKILL)
        pool._workers[0].proc.join()
        assert pool.map(_square, [5, 6, 7, 8]) == [25, 36, 49, 64]
        assert pool.methods == [start, start] and pool.reruns == 1


def test_the_start_method_comes_from_the_argument_or_the_environment(monkeypatch):
    from headneck.errors import HeadneckError
    from headneck.studies.pool import START_ENV, start_method

    monkeypatch.delenv(START_ENV, raising=False)
    assert start_method() == "auto" and WorkerPool(1).start_method == "auto"
    monkeypatch.setenv(START_ENV, " Spawn ")
    assert start_method() == "spawn" and WorkerPool(1).start_method == "spawn"
    assert WorkerPool(1, start="auto").start_method == "auto"  # the argument wins
    monkeypatch.setenv(START_ENV, "forkserver")
    with pytest.raises(HeadneckError, match=r"\$HEADNECK_POOL_START must be one of auto, fork, spawn, got 'forkserver'"):
        WorkerPool(1)
    with pytest.raises(HeadneckError, match=r"WorkerPool\(start=\.\.\.\) must be one of .* got 'threads'"):
        WorkerPool(1, start="threads")


def _in_a_fresh_process(tmp_path, body):
    """Run ``body`` (test code) in a new interpreter, which has no thread but its main one (this one may hold
    threads of earlier tests: tqdm's monitor, Dask's offload thread), and fail with its output if it fails."""
    import subprocess
    import sys

    script = tmp_path / "fresh.py"
    script.write_text("if __name__ == '__main__':  # a spawned worker imports this file as its main\n"
                      + textwrap.indent(textwrap.dedent(body), "    "))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                          cwd=str(tmp_path))
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stdout + done.stderr


@needs_fork
def test_auto_forks_and_falls_back_to_spawn_while_a_thread_or_an_hdf5_file_is_open(tmp_path):
    _in_a_fresh_process(tmp_path, """
        import threading
        import h5py
        from headneck.studies.pool import WorkerPool, fork_unsafe_reason

        assert fork_unsafe_reason() is None
        with WorkerPool(1, start="auto") as pool:
            assert pool.map(abs, [-2]) == [2] and pool.methods == ["fork"] and pool.spawn_reason is None
        stop = threading.Event()
        thread = threading.Thread(target=stop.wait, daemon=True)
        thread.start()
        assert fork_unsafe_reason() == "1 other thread(s) alive in this process"
        with WorkerPool(1, start="auto") as pool:
            assert pool.map(abs, [-5]) == [5] and pool.methods == ["spawn"] and "thread" in pool.spawn_reason
        stop.set()
        thread.join()
        with h5py.File("open.h5", "w"):
            assert fork_unsafe_reason() == "an HDF5 file is open in this process"
            with WorkerPool(1, start="auto") as pool:
                assert pool.map(abs, [-4]) == [4] and pool.methods == ["spawn"]
        assert fork_unsafe_reason() is None
        print("ok")
        """)


def _ignore(signum, frame):
    pass


@needs_fork
def test_a_forked_worker_takes_the_default_sigterm_and_ends_when_its_parent_is_gone(tmp_path):
    """A SIGTERM handler of this process is not the worker's (terminate() ends it); and a worker whose
    parent died (SIGKILL: no close) sees its pipe end and exits, which it could not with its own copy of
    the parent's end open."""
    import subprocess
    import sys
    import time

    old = signal.signal(signal.SIGTERM, _ignore)
    pool = WorkerPool(1, start="fork")
    try:
        assert pool.map(_square, [2]) == [4]
        proc = pool._workers[0].proc
        proc.terminate()
        proc.join(timeout=30)
        assert proc.exitcode == -signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, old)
        for w in pool._workers:
            w.proc.kill()
        pool.close()
    script = tmp_path / "orphan.py"
    script.write_text(textwrap.dedent("""
        import os, signal, sys
        from headneck.studies.pool import WorkerPool
        pool = WorkerPool(2, start="fork")
        assert pool.map(abs, [-1, -2]) == [1, 2]
        print(*[w.proc.pid for w in pool._workers], flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """))
    with open(tmp_path / "pids", "w") as out:  # a file, not a pipe: orphans holding it cannot block the run
        subprocess.run([sys.executable, str(script)], stdout=out, stderr=subprocess.STDOUT, timeout=120)
    text = (tmp_path / "pids").read_text()
    pids = [int(p) for p in text.split()]
    assert len(pids) == 2, text
    deadline = time.monotonic() + 60.0  # a liveness bound, not a speed test: they exit at once when it holds
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in pids if _running(p)]
    for p in alive:
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their parent"


def _running(pid):
    """True while process ``pid`` exists and is not a zombie (an orphan is reaped by init)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@needs_fork
def test_a_sweep_with_a_progress_bar_forks_its_workers(tmp_path):
    """run_sweeps starts the pool's workers before tqdm's bar exists, and its bar leaves no monitor thread
    behind (tqdm keeps its own after the last bar closed), so that the pool can fork after the sweep."""
    _in_a_fresh_process(tmp_path, """
        from headneck.studies.design import parse_design
        from headneck.studies.pool import WorkerPool
        from headneck.studies.runner import _outcome, run_sweeps

        def pid(task):
            return _outcome(task, "success", "", {"peak": 1.0}, {"peak": "s"})

        design = parse_design("[design]\\nkind = 'factorial'\\nname = 'bar'\\n[factors]\\n"
                              "impact_type = ['HVI', 'IVI', 'LVI']\\n[base.impact]\\nlocation = 'AC'\\n[base.simulation]\\nt_end = 0.004\\n")
        with WorkerPool(2, start="auto") as pool:
            run_sweeps([(design, "o")], pool=pool, worker_function=pid, progress=True)
            assert pool.methods == ["fork", "fork"], pool.methods
        import threading
        from headneck.studies.pool import fork_unsafe_reason
        assert fork_unsafe_reason() is None, threading.enumerate()  # no thread of the bar's left
        print("ok")
        """)


def _pid_and_module(name):
    import sys

    return os.getpid(), name in sys.modules


@needs_fork
@pytest.mark.parametrize("start", ["fork", "spawn"])
def test_renew_replaces_the_workers_by_fresh_forks_that_have_this_processs_imports(start):
    """WorkerPool.renew: fresh forks of this process (what it imported since the workers started is theirs
    without an import), the old workers stopped; a spawning pool keeps its workers."""
    import sys

    name = "headneck_renew_probe"
    with WorkerPool(2, start=start) as pool:
        before = pool.map(_pid_and_module, [name, name])
        assert [has for _, has in before] == [False, False]
        old = [w.proc for w in pool._workers]
        monkeypatched = type(sys)(name)
        sys.modules[name] = monkeypatched  # "imported" here after the workers started
        try:
            assert pool.renew() is (start == "fork")
            after = pool.map(_pid_and_module, [name, name])
        finally:
            del sys.modules[name]
        if start == "fork":
            assert [has for _, has in after] == [True, True] and pool.methods == ["fork", "fork"]
            assert not {pid for pid, _ in after} & {pid for pid, _ in before}
        else:
            assert after == before and [w.proc for w in pool._workers] == old
        assert pool.map(_square, [4, 5]) == [16, 25]
    assert all(p.exitcode == 0 for p in old)  # the replaced ones stopped and reaped by close()


@needs_fork
def test_a_study_imports_matplotlib_here_while_its_cases_run_and_draws_on_fresh_forks(tmp_path):
    _in_a_fresh_process(tmp_path, """
        import sys
        from headneck.studies import pool as P
        from headneck.studies.study import run_study

        renewed = []
        renew = P.WorkerPool.renew

        def spy(self):
            renewed.append(("matplotlib.figure" in sys.modules, renew(self)))
            return renewed[-1][1]

        P.WorkerPool.renew = spy
        assert "matplotlib.figure" not in sys.modules
        res = run_study("s", quick=True, workers=2, progress=True)  # the bar leaves no thread behind
        assert res.success and renewed == [(True, True)], renewed
        print("ok")
        """)


def _freeze_counts(_=None):
    import gc

    from headneck.studies.pool import inherited_freeze_count

    return inherited_freeze_count(), gc.get_freeze_count()


@needs_fork
def test_a_forked_worker_inherits_this_processs_objects_frozen_and_an_output_job_unfreezes_them_after():
    """This process's objects frozen around the fork (the worker's collector never walks its copies of
    them), this process's own collector left as it was; report._call in the worker freezes what the worker
    made too and unfreezes everything after the job (nothing of an earlier job stays frozen)."""
    import gc

    from headneck.studies.report import _call

    assert gc.get_freeze_count() == 0
    with WorkerPool(1, start="fork") as pool:
        ((inherited, frozen),) = pool.map(_freeze_counts, [0])
        assert gc.get_freeze_count() == 0 and inherited > 0 and frozen == inherited
        ((_, during),) = pool.map(_call, [(_freeze_counts, ())])
        assert during >= inherited
        assert pool.map(_freeze_counts, [0]) == [(inherited, 0)]
    with WorkerPool(1, start="spawn") as pool:
        assert pool.map(_freeze_counts, [0]) == [(0, 0)]


@needs_fork
def test_workers_stopped_before_they_started_exit_quietly(capfd):
    """Workers renewed (or closed) the moment they were forked, before they reported themselves started:
    exit code 0 and no traceback of a broken pipe."""
    pool = WorkerPool(2, start="fork")
    pool.start()
    first = [w.proc for w in pool._workers]
    assert pool.renew() and pool.renew()
    pool.close()
    assert all(p.exitcode == 0 for p in first)
    assert "Traceback" not in capfd.readouterr().err
