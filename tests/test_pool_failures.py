"""A pool whose workers cannot start fails clearly (headneck.studies.pool): workers that die before they
report themselves started (or while idle) count against WorkerPool.max_early_deaths; past it the jobs not
run fail with one message (what happened, the likely cause, the fix) instead of costing a fresh worker
each. A worker that dies in a job (a crash in a case), its first job included, fails only that job and is
replaced, however many such jobs come in a row. Real processes throughout."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from headneck.studies import pool as pool_module
from headneck.studies.design import parse_design
from headneck.studies.pool import NOT_RUN, WorkerPool
from headneck.studies.runner import _outcome, run_sweep
from headneck.studies.summary import read_summary


def _exit_always(x):
    os._exit(3)  # as a worker the system kills, or a crash in compiled code


def _exit_on(x):
    if x < 0:
        os._exit(5)
    return 2 * x


def _message(item, message):
    return message


def test_a_script_without_a_main_guard_stops_the_pool_with_one_message(tmp_path):
    """Under spawn, each worker imports the script as its main module and runs it again, which fails
    in Python's bootstrapping (a RuntimeError, exit code 1) before the worker reads a job: no job is
    lost to those deaths, and every job comes back with the one message naming the guard."""
    script = tmp_path / "unguarded.py"
    script.write_text(textwrap.dedent("""
        from headneck.studies.pool import WorkerPool

        pool = WorkerPool(2, start="spawn")
        results = [r for _, r in pool.run(list(range(6)), abs, lambda item, message: message)]
        pool.close()
        print(len(results), len(set(results)), pool._early_deaths, pool.max_early_deaths)
        print(results[0])
        """))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                          cwd=str(tmp_path))
    assert done.returncode == 0, done.stdout + done.stderr
    counts, message = done.stdout.strip().splitlines()
    n, distinct, deaths, limit = map(int, counts.split())
    assert (n, distinct) == (6, 1)  # every job: the same message, none lost as "died while running"
    assert limit <= deaths <= limit + 1  # the first two and their replacements, no more
    assert message.startswith("not run: ") and "during its start-up (exit code 1), before it read a job" in message
    assert 'if __name__ == "__main__":' in message and "workers=0" in message
    assert "bootstrapping phase" in done.stderr  # Python's own error, which the message points to


@pytest.mark.parametrize("n_workers", [1, 2])
def test_jobs_that_crash_their_first_worker_in_a_row_fail_only_themselves(n_workers):
    """More crashing jobs first than max_early_deaths, no job finishing in between (with one worker each
    crash kills the worker the last crash's replacement was): each fails with its own message and the
    good jobs after them all run (a sweep hands out its costliest, most alike cases first)."""
    with WorkerPool(n_workers, start="fork") as pool:
        bad = [-k for k in range(1, pool.max_early_deaths + 3)]
        results = dict(pool.run(bad + list(range(1, 7)), _exit_on, _message))
        assert [results[x] for x in range(1, 7)] == [2, 4, 6, 8, 10, 12]
        assert all("died (exit code 5) while running this case" in results[x] for x in bad)
        assert len({results[x] for x in bad}) == len(bad)  # each its own worker's message
        assert pool.broken is None and pool._early_deaths == 0
        every = dict(pool.run(list(range(8)), _exit_always, _message))  # every job crashes: each fails, once
        assert all("died (exit code 3) while running this case" in every[x] for x in range(8))
        assert pool.broken is None and pool.map(_exit_on, [1, 2]) == [2, 4] and pool.reruns == 0


def _kill_or_double(x):
    if x < 0:
        os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer does
    return 2 * x


def test_a_worker_killed_in_a_job_fails_that_job_saying_sigkill_and_the_pool_goes_on():
    with WorkerPool(2, start="fork") as pool:
        results = dict(pool.run([-1, -2, -3, -4, 1, 2], _kill_or_double, _message))
        assert [results[1], results[2]] == [2, 4] and pool.broken is None
        assert all("died (exit code -9) while running this case (SIGKILL: the out-of-memory killer" in results[x]
                   for x in (-1, -2, -3, -4))


def test_workers_that_die_at_start_up_stop_the_pool_and_map_runs_the_rest_here(monkeypatch):
    """Forked workers that exit before they report themselves started (as a spawned worker of an unguarded
    script does): no job is lost to them, the pool breaks after max_early_deaths, every job comes back with
    its one message, and map then runs its jobs here."""
    monkeypatch.setattr(pool_module._AfterFork, "__call__", lambda self: os._exit(4))  # runs in each child
    with WorkerPool(2, start="fork") as pool:
        results = dict(pool.run(list(range(8)), abs, _message))
        assert sorted(results) == list(range(8)) and {results[i] for i in range(8)} == {pool.broken}
        assert pool.broken.startswith(NOT_RUN) and "during its start-up (exit code 4), before it read a job" in pool.broken
        assert pool.max_early_deaths <= pool._early_deaths <= pool.max_early_deaths + 1
        assert pool.map(_exit_on, [1, 2]) == [2, 4] and pool.reruns == 2  # none of them on a worker


def test_a_crash_in_a_job_fails_only_that_job_and_its_worker_is_replaced():
    with WorkerPool(2, start="fork") as pool:
        first = dict(pool.run([-1, -2, 1, 2, 3], _exit_on, _message))  # two first jobs crash
        assert [first[x] for x in (1, 2, 3)] == [2, 4, 6]
        assert all("died (exit code 5) while running this case" in first[x] for x in (-1, -2))
        assert pool.broken is None
        # deaths in jobs count towards no limit, wherever they come
        later = dict(pool.run([4, 5, -3, 6, 7, -4, 8], _exit_on, _message))
        assert pool.broken is None
        assert [later[x] for x in (4, 5, 6, 7, 8)] == [8, 10, 12, 14, 16]
        assert all("died (exit code 5)" in later[x] for x in (-3, -4))
        assert pool.map(_exit_on, [9, 10]) == [18, 20] and pool.size == 2 and pool.reruns == 0


#: 12 short cases, the 4 LVI ones the costliest (handed out first)
_DESIGN = textwrap.dedent("""
    [design]
    kind = "factorial"
    name = "dying"
    [factors]
    impact_type = ["LVI", "IVI", "HVI"]
    eccentric_multiplier = [1.2, 1.4, 1.6, 1.8]
    [base.impact]
    location = "AC"
    [base.simulation]
    t_end = 0.004
    output_step = 1e-3
    """)


def _crash_lvi(task):
    """LVI cases kill their worker (they go out first: the costliest); every other case succeeds."""
    if task.case_id.startswith("LVI"):
        os._exit(3)
    return _outcome(task, "success", "", {"peak": 1.0}, {"peak": "-"})


def test_a_sweep_whose_first_cases_crash_records_them_failed_and_runs_the_rest(tmp_path):
    design = parse_design(_DESIGN)
    rep = run_sweep(design, tmp_path / "o", workers=2, worker_function=_crash_lvi, progress=False)
    lvi = [c.case_id for c in design.cases if c.case_id.startswith("LVI")]
    assert len(lvi) == 4 and sorted(rep.computed) == sorted(c.case_id for c in design.cases)
    assert set(rep.failed) == set(lvi)  # 4 crashes first, more than max_early_deaths (3): the rest all ran
    assert all("died (exit code 3) while running this case" in m for m in rep.failed.values())
    rows = {r["case_id"]: r for r in read_summary(tmp_path / "o")}
    assert all(rows[c]["status"] == "success" for c in rows if c not in lvi) and len(rows) == 12
    assert all(rows[c]["status"] == "failed" and rows[c]["message"] == rep.failed[c] for c in rep.failed)
    assert not list((tmp_path / "o" / "cases").glob("*.h5"))


def test_the_sweep_command_prints_a_broken_pools_message_once_and_records_it_for_every_case(tmp_path):
    """`headneck sweep` from a script without a main guard under spawn (a real broken pool): the long
    message once, then one line with how many cases were not run and where; every case's summary row
    has the full message."""
    (tmp_path / "d.toml").write_text(_DESIGN)
    script = tmp_path / "unguarded.py"
    script.write_text(textwrap.dedent("""
        import sys
        from headneck.cli import main

        sys.exit(main(["sweep", "d.toml", "-o", "out", "--workers", "2", "--quiet"]))
        """))
    env = {**os.environ, "HEADNECK_POOL_START": "spawn"}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300,
                          cwd=str(tmp_path), env=env)
    assert done.returncode == 1, done.stdout + done.stderr
    ours = [line for line in done.stderr.splitlines() if line.startswith("headneck: ")]
    assert len(ours) == 2, done.stderr
    rows = read_summary(tmp_path / "out")
    message = rows[0]["message"]
    assert len(rows) == 12 and all(r["status"] == "failed" and r["message"] == message for r in rows)
    assert message.startswith(NOT_RUN) and ours[0].endswith(f" failed: {message}")
    assert ours[1].startswith("headneck: 12 cases not run (") and ours[1].endswith(" in out/summary.csv")
    assert "dying: 12 cases, 12 computed, 0 already finished, 0 stopped, 12 failed" in done.stdout


def test_failure_groups_gather_cases_by_message_in_first_order():
    from headneck.studies.runner import failure_groups

    groups = failure_groups({"a": "x", "b": NOT_RUN + "why", "c": "x", "d": NOT_RUN + "why", "e": "y"})
    assert [(g.message, g.case_ids, g.not_run) for g in groups] == [
        ("x", ("a", "c"), False), (NOT_RUN + "why", ("b", "d"), True), ("y", ("e",), False)]
