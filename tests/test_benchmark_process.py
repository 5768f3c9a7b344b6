"""experiments/benchmark_process.py's pieces that run without OpenSim (STYLE.md: experiment scripts are exercised
in the suite): a child's CPU accounting (``os.wait4``), a failing child stopping the benchmark, and the case files
it writes (the full case and its 1 ms start-up versions parse as cases with what the script says they hold)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import benchmark_process as bp  # noqa: E402

from headneck.io.case import parse_case  # noqa: E402


def test_timed_charges_the_childs_own_cpu():
    busy = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.2: pass\n"
    wall, cpu = bp.timed([sys.executable, "-c", busy], dict(os.environ))
    assert cpu >= 0.2  # the child's busy loop, measured by the child itself
    assert wall >= cpu * 0.9  # one thread of work: CPU cannot much exceed the wall time it took
    idle_wall, idle_cpu = bp.timed([sys.executable, "-c", "import time; time.sleep(0.3)"], dict(os.environ))
    assert idle_wall >= 0.3 and idle_cpu < 0.2  # sleeping costs wall time, not CPU


def test_a_failing_child_stops_the_benchmark():
    with pytest.raises(subprocess.CalledProcessError):
        bp.timed([sys.executable, "-c", "raise SystemExit(3)"], dict(os.environ))


@pytest.mark.parametrize("name", list(bp.CASES))
def test_case_files(name):
    rtol = bp.EQUAL_ERROR_RTOL[name]
    full = parse_case(bp.case_text(name, rtol))
    short = parse_case(bp.case_text(name, rtol, t_end=0.001, method="BDF"))
    assert full.simulation.rtol == rtol and full.simulation.atol == pytest.approx(rtol / 100)
    assert full.simulation.t_end == bp.CASES[name][1] and full.simulation.output_step == 5e-4
    assert short.simulation.t_end == 0.001 and short.simulation.method == "BDF"
    if full.impact is not None:
        assert full.impact.onset == 0.005 and short.impact.onset == 0.0005  # before the short case's end
