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

import numpy as np
import pytest

from headneck import kernel_loading

numba = pytest.importorskip("numba")
REPO = Path(__file__).resolve().parents[1]
ELF = sys.platform.startswith("linux")

MODULE = """
import numpy as np
from numba import njit, vectorize

@vectorize(["float64(float64)"], cache=True)
def twice(x):
    return 2.0 * x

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
registries = "numba.cpython.listobj" in sys.modules  # imported by numba's refresh of its target context
r = r + lazymod.twice(v)  # a cached ufunc of another library: numba's own load (its wrapper needs the registries)
linked = None
if sys.argv[2] == "link":  # a kernel compiled in this process that calls the cached one: numba links its bitcode
    from numba import njit
    @njit
    def later(v):
        return lazymod.kernel(v).sum() + lazymod.leaf(0.5)
    linked = float(later(v))
    assert "_headneck_bitcode" not in lib.__dict__, "linking did not take the kept bitcode"
    assert "numba.cpython.listobj" in sys.modules, "the compiler did not refresh numba's registries"
print(json.dumps({"installed": kernel_loading.installed(), "lazy": lazy, "r": r.tolist(), "linked": linked,
                  "registries": registries}))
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
    # another library's kernels load with numba's refresh of its target context (the package's: below)
    assert checked["registries"] and plain["registries"]


@pytest.mark.skipif(not ELF, reason="the cheaper load reads ELF objects (Linux)")
def test_a_kernel_compiled_later_links_against_a_lazily_loaded_one(cached):
    tmp_path, _ = cached
    ours, numbas = _run(tmp_path, "", "link"), _run(tmp_path, "0", "link")  # the later kernel compiles after
    assert ours["lazy"] and not numbas["lazy"]  # its compiler's refresh of the registries (asserted in the child)
    assert ours["linked"] == numbas["linked"] and ours["r"] == numbas["r"]


@pytest.mark.skipif(not ELF, reason="the package's own kernels are checked where the cheaper load runs")
def test_the_packages_kernels_load_with_numbas_symbols(tmp_path):
    """A short compiled case (BDF, so the solver Jacobian's kernel loads too) in fresh processes: after one that
    fills the cache where it is not yet, one loads every kernel the cheaper way in check mode and one by numba's
    own load; their HDF5 files are equal dataset by dataset."""
    h5py = pytest.importorskip("h5py")
    case = tmp_path / "short.toml"
    case.write_text('[impact]\nlocation = "AC"\ntype = "IVI"\nonset = 0.0005\n'
                    '[simulation]\nt_end = 0.001\noutput_step = 5e-4\nmethod = "BDF"\n')
    code = ("import sys; from headneck.simulation.run import simulate_file; from headneck import kernel_loading; "
            "simulate_file(sys.argv[1], sys.argv[2]); print('numba.cpython.listobj' in sys.modules, "
            "kernel_loading.installed(), kernel_loading.lazy_loads)")
    seen = {}
    for label, mode in (("fill", "0"), ("check", "check"), ("numba", "0")):
        env = {**os.environ, kernel_loading.ENV: mode, "PYTHONPATH": str(REPO), "HEADNECK_NO_NUMBA": "0"}
        r = subprocess.run([sys.executable, "-c", code, str(case), str(tmp_path / f"{label}.h5")], env=env,
                           capture_output=True, text=True, timeout=900, check=False)
        assert r.returncode == 0, r.stderr[-3000:]
        seen[label] = r.stdout.split()[-3:]
    assert seen["check"][1] == "True" and int(seen["check"][2]) >= 5, seen  # the RHS's, Jacobian's, outputs' ...
    assert seen["numba"][1:] == ["False", "0"]
    # the package's kernels loaded without numba's refresh of its target context (its implementations' modules
    # never imported), and gave the same numbers (below); numba's own load imported them
    assert seen["check"][0] == "False" and seen["numba"][0] == "True", seen
    with h5py.File(tmp_path / "check.h5") as a, h5py.File(tmp_path / "numba.h5") as b:
        names = []
        a.visit(lambda n: names.append(n) if isinstance(a[n], h5py.Dataset) else None)
        assert len(names) > 20
        for n in names:
            assert np.array_equal(a[n][()], b[n][()]), n


def _object(ir):
    """An ELF object of the LLVM IR ``ir``, as numba's codegen would emit it."""
    from llvmlite import binding as ll

    ll.initialize_native_target()
    ll.initialize_native_asmprinter()
    machine = ll.Target.from_default_triple().create_target_machine(codemodel="default")
    return machine.emit_object(ll.parse_assembly(ir))


@pytest.mark.skipif(not ELF, reason="ELF objects are what this platform's LLVM emits on Linux")
def test_defined_symbols_of_an_object():
    obj = _object("define i32 @f(i32 %x) {\n  ret i32 %x\n}\n"
                  "define internal i32 @h() {\n  ret i32 2\n}\n"
                  "@g = global i32 1\n@p = private constant [2 x i32] [i32 1, i32 2]\n"
                  "declare i32 @outside(i32)\n"
                  "define i32 @calls(i32 %x) {\n  %r = call i32 @outside(i32 %x)\n  ret i32 %r\n}\n")
    found = kernel_loading.defined_symbols(obj)
    assert {"f", "g", "calls"} <= found  # defined functions and data
    assert "outside" not in found and "p" not in found  # undefined; private (a local label, no symbol)
    assert kernel_loading.defined_symbols(obj[:200]) is None  # truncated: its section table is gone
    no_sections = bytearray(obj)
    no_sections[0x3C:0x3E] = b"\0\0"  # e_shnum = 0
    assert kernel_loading.defined_symbols(bytes(no_sections)) is None


def test_defined_symbols_rejects_what_is_not_an_elf64_object():
    assert kernel_loading.defined_symbols(b"") is None
    assert kernel_loading.defined_symbols(b"\x7fELF" + b"\x01\x01" + bytes(100)) is None  # 32-bit
    assert kernel_loading.defined_symbols(b"\xcf\xfa\xed\xfe" + bytes(100)) is None  # Mach-O


@pytest.mark.parametrize("version, value, expected", [("0.70.0", "", False), ("0.58.1", "", False),
                                                      ("0.68.1", "off", False), ("0.68.1", "", True)])
def test_installed_only_for_the_tested_numba_and_when_not_turned_off(version, value, expected):
    code = ("import numba; numba.__version__ = %r; from headneck import kernel_loading; "
            "print(kernel_loading.install(), kernel_loading.installed())" % version)
    env = {**os.environ, kernel_loading.ENV: value, "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == [str(expected)] * 2
