"""A pool whose workers cannot start fails clearly (headneck.studies.pool): workers that die before finishing
any job count against WorkerPool.max_early_deaths; past it the jobs not run fail with one message (what
happened, the likely cause, the fix) instead of costing a fresh worker each. A worker that dies in a job
(a crash in a case) still fails only that job and is replaced. Real processes throughout."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from headneck.studies.design import parse_design
from headneck.studies.pool import WorkerPool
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


def test_workers_that_die_in_their_first_job_stop_the_pool_and_map_runs_the_rest_here():
    with WorkerPool(2, start="fork") as pool:
        results = dict(pool.run(list(range(8)), _exit_always, _message))
        assert sorted(results) == list(range(8))
        died = [i for i, m in results.items() if "died (exit code 3) while running this case" in m]
        stopped = [i for i, m in results.items() if m.startswith("not run: ")]
        assert sorted(died + stopped) == list(range(8)) and stopped  # each job failed, once
        assert len(died) <= pool.max_early_deaths + pool.n_workers - 1  # not a fresh worker per job
        assert pool.broken in {results[i] for i in stopped}
        assert "in its first job (exit code 3)" in pool.broken and "out of memory" in pool.broken
        assert pool.size == 0
        # a broken pool starts no worker: map runs its jobs here (none of them started in a worker)
        assert pool.map(_exit_on, [1, 2]) == [2, 4] and pool.reruns == 2 and pool.size == 0


def test_a_crash_in_a_job_fails_only_that_job_and_its_worker_is_replaced():
    with WorkerPool(2, start="fork") as pool:
        first = dict(pool.run([-1, -2, 1, 2, 3], _exit_on, _message))  # two first jobs crash: under the limit
        assert [first[x] for x in (1, 2, 3)] == [2, 4, 6]
        assert all("died (exit code 5) while running this case" in first[x] for x in (-1, -2))
        assert pool.broken is None
        # four deaths of workers that finished no job in all, past the limit of 3, but never 3 in a row:
        # each job finished in between resets the count
        later = dict(pool.run([4, 5, -3, 6, 7, -4, 8], _exit_on, _message))
        assert pool.broken is None
        assert [later[x] for x in (4, 5, 6, 7, 8)] == [8, 10, 12, 14, 16]
        assert all("died (exit code 5)" in later[x] for x in (-3, -4))
        assert pool.map(_exit_on, [9, 10]) == [18, 20] and pool.size == 2 and pool.reruns == 0


def _only_lvi(task):
    """LVI cases succeed (they go out first: the costliest); every other case kills its worker."""
    if not task.case_id.startswith("LVI"):
        os._exit(3)
    return _outcome(task, "success", "", {"peak": 1.0}, {"peak": "-"})


def test_a_sweep_whose_workers_keep_dying_keeps_its_results_and_records_the_rest_failed(tmp_path):
    design = parse_design(textwrap.dedent("""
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
        """))
    rep = run_sweep(design, tmp_path / "o", workers=2, worker_function=_only_lvi, progress=False)
    lvi = [c.case_id for c in design.cases if c.case_id.startswith("LVI")]
    assert len(lvi) == 4 and sorted(rep.computed) == sorted(c.case_id for c in design.cases)
    assert set(rep.failed) == {c.case_id for c in design.cases} - set(lvi)
    assert any(m.startswith("not run: ") for m in rep.failed.values())  # the pool stopped, saying why
    rows = {r["case_id"]: r for r in read_summary(tmp_path / "o")}
    assert all(rows[c]["status"] == "success" for c in lvi)  # the results before it are kept
    assert all(rows[c]["status"] == "failed" and rows[c]["message"] == rep.failed[c] for c in rep.failed)
    assert not list((tmp_path / "o" / "cases").glob("*.h5"))
