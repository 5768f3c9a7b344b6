"""headneck.compiled.lazy_kernel binds a kernel's helpers only when numba compiles it: on a compile (a cold cache,
and again for a second signature) the helpers become numba functions, on a load from numba's cache they stay Python
(a cached kernel needs none of them), and a kernel that calls another module's helpers binds them through its
``prepare`` hook. Fresh processes on a small module with its own numba cache folder (NUMBA_CACHE_DIR), as the
package's kernels meet a cold, warm or partly warm cache (no timing)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("numba")
REPO = Path(__file__).resolve().parents[1]

HELPERS = '''
from headneck.compiled import lazy_kernel

def h(x):
    return x + 1.0

def g(x):
    return 2.0 * h(x)

def _k1(x):
    return g(x)

HELPERS = ("h", "g")

def k1():
    return lazy_kernel(_k1, globals(), HELPERS, inline=True)
'''

USER = '''
import lazy_a
from headneck.compiled import bind_helpers, lazy_kernel

def _k3(x):
    return a_g(x) + 1.0  # noqa: F821  (bound by _prepare)

def _prepare():
    bind_helpers(vars(lazy_a), lazy_a.HELPERS, inline=True)
    globals()["a_g"] = lazy_a.g

def k3():
    return lazy_kernel(_k3, globals(), (), inline=True, prepare=_prepare)
'''

SCRIPT = '''
import json, sys
sys.path.insert(0, sys.argv[1])
import lazy_a, lazy_b
bound = lambda: all(hasattr(getattr(lazy_a, n), "py_func") for n in lazy_a.HELPERS)
out = {}
k1 = lazy_a.k1()
out["k1"] = k1(1.0)
out["hits"] = sum(k1.stats.cache_hits.values())
out["bound_after_k1"] = bound()
if sys.argv[2] == "int":  # a second signature: numba compiles, the helpers are bound for it
    out["k1_int"] = k1(1)
    out["bound_after_int"] = bound()
if sys.argv[2] == "user":  # lazy_b compiles (its cache is removed) while lazy_a's k1 came from the cache
    out["k3"] = lazy_b.k3()(1.0)
print(json.dumps(out))
'''


def _run(folder, cache, what):
    env = {**os.environ, "PYTHONPATH": str(REPO), "NUMBA_CACHE_DIR": str(cache), "HEADNECK_NO_NUMBA": ""}
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(folder), what], env=env, capture_output=True, text=True,
                       timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_helpers_are_bound_on_a_compile_and_not_on_a_cache_load(tmp_path):
    (tmp_path / "lazy_a.py").write_text(textwrap.dedent(HELPERS))
    (tmp_path / "lazy_b.py").write_text(textwrap.dedent(USER))
    cache = tmp_path / "numba_cache"
    cold = _run(tmp_path, cache, "")
    assert cold == {"k1": 4.0, "hits": 0, "bound_after_k1": True}  # compiled: (1 + 1) * 2
    warm = _run(tmp_path, cache, "int")
    assert warm["k1"] == 4.0 and warm["hits"] == 1 and warm["bound_after_k1"] is False  # from the cache: unbound
    assert warm["k1_int"] == 4.0 and warm["bound_after_int"] is True  # a new signature compiles: bound
    for cached in cache.rglob("lazy_b.*"):
        cached.unlink()
    user = _run(tmp_path, cache, "user")  # k1 from the cache, k3 compiled: prepare binds what it calls
    assert user["hits"] == 1 and user["bound_after_k1"] is False and user["k3"] == 5.0
