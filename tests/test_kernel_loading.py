"""The cheaper load of numba's cached kernels (headneck.kernel_loading): the defined symbols read from a cached
object's ELF symbol table are the ones numba derives from its bitcode, a kernel loaded that way gives the same
numbers as numba's own load, a kernel compiled later still links against it (the bitcode parsed then), and
anything it does not recognize falls back to numba's own load. Fresh processes, since a kernel compiled in the
process itself never goes through the cache (no timing: the speed is in experiments/benchmark_startup.py and
benchmark_process.py)."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from headneck import kernel_loading

numba = pytest.importorskip("numba")
REPO = Path(__file__).resolve().parents[1]
ELF = sys.platform.startswith("linux")

MODULE = """
import numpy as np
from numba import njit

@njit(cache=True)
def leaf(x):
    return np.sin(x) * 2.0 + np.sqrt(np.abs(x))

@njit(cache=True)
def kernel(v):
    out = np.empty_like(v)
    for i in range(v.size):
        out[i] = leaf(v[i]) + i
    return out
"""

SCRIPT = """
import sys, json
sys.path.insert(0, sys.argv[1])
import numpy as np
from headneck import compiled, kernel_loading
compiled.enabled()  # as every compiled path of the package does first: installs the load
import lazymod
v = np.linspace(-2.0, 3.0, 7)
r = lazymod.kernel(v)
lib = lazymod.kernel.overloads[lazymod.kernel.signatures[0]].library
lazy = "_headneck_bitcode" in lib.__dict__
linked = None
if sys.argv[2] == "link":  # a kernel compiled in this process that calls the cached one: numba links its bitcode
    from numba import njit
    @njit
    def later(v):
        return lazymod.kernel(v).sum() + lazymod.leaf(0.5)
    linked = float(later(v))
    assert "_headneck_bitcode" not in lib.__dict__, "linking did not take the kept bitcode"
print(json.dumps({"installed": kernel_loading.installed(), "lazy": lazy, "r": r.tolist(), "linked": linked}))
"""


def _run(tmp_path, mode, what="load"):
    env = {**os.environ, kernel_loading.ENV: mode, "PYTHONPATH": str(REPO), "HEADNECK_NO_NUMBA": ""}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path), what], env=env, capture_output=True,
                         text=True, check=False, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    import json

    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture
def cached(tmp_path):
    (tmp_path / "lazymod.py").write_text(textwrap.dedent(MODULE))
    first = _run(tmp_path, "0")  # compiles and writes the cache (nothing loaded from it)
    assert not first["lazy"]
    return tmp_path, first


@pytest.mark.skipif(not ELF, reason="the cheaper load reads ELF objects (Linux); elsewhere numba's own load runs")
def test_load_gives_numbas_symbols_and_numbers(cached):
    tmp_path, first = cached
    checked = _run(tmp_path, "check")  # raises in the child if the ELF symbols differ from the bitcode's
    assert checked["installed"] and checked["lazy"], "the kernel did not go through the cheaper load"
    assert checked["r"] == first["r"]  # bit for bit (json round-trips float64 exactly)
    plain = _run(tmp_path, "0")
    assert not plain["installed"] and not plain["lazy"] and plain["r"] == first["r"]


@pytest.mark.skipif(not ELF, reason="the cheaper load reads ELF objects (Linux)")
def test_a_kernel_compiled_later_links_against_a_lazily_loaded_one(cached):
    tmp_path, _ = cached
    ours, numbas = _run(tmp_path, "", "link"), _run(tmp_path, "0", "link")
    assert ours["lazy"] and not numbas["lazy"]
    assert ours["linked"] == numbas["linked"] and ours["r"] == numbas["r"]


@pytest.mark.skipif(not ELF, reason="the package's own kernels are checked where the cheaper load runs")
def test_the_packages_kernels_load_with_numbas_symbols(tmp_path):
    """A short compiled case (BDF, so the solver Jacobian's kernel loads too) twice in fresh processes: the
    second loads every kernel from the cache in check mode, and its trajectory equals numba's own load's."""
    case = tmp_path / "short.toml"
    case.write_text('[impact]\nlocation = "AC"\ntype = "IVI"\nonset = 0.0005\n'
                    '[simulation]\nt_end = 0.001\noutput_step = 5e-4\nmethod = "BDF"\n')
    code = ("import sys, h5py, numpy as np; from headneck.simulation.run import simulate_file; "
            "from headneck import kernel_loading; simulate_file(sys.argv[1], sys.argv[2]); "
            "f = h5py.File(sys.argv[2]); print(kernel_loading.installed(), float(np.abs(f['coordinates/q'][()]).sum()))")
    outs = {}
    for mode in ("0", "check", "0"):  # the first fills the cache where it is not yet
        env = {**os.environ, kernel_loading.ENV: mode, "PYTHONPATH": str(REPO), "HEADNECK_NO_NUMBA": "0"}
        r = subprocess.run([sys.executable, "-c", code, str(case), str(tmp_path / f"{mode}.h5")], env=env,
                           capture_output=True, text=True, timeout=900, check=False)
        assert r.returncode == 0, r.stderr[-3000:]
        outs[mode] = r.stdout.split()
    assert outs["check"][0] == "True" and outs["0"][0] == "False"
    assert outs["check"][1] == outs["0"][1]


def test_defined_symbols_rejects_what_is_not_an_elf64_object():
    assert kernel_loading.defined_symbols(b"") is None
    assert kernel_loading.defined_symbols(b"\x7fELF" + b"\x01\x01" + bytes(100)) is None  # 32-bit
    assert kernel_loading.defined_symbols(b"\xcf\xfa\xed\xfe" + bytes(100)) is None  # Mach-O

