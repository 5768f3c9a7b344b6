"""The source stamp of numba's on-disk cache (headneck.compiled.check_kernel_cache): a changed kernel
source, or a changed module a kernel imports from, clears the cache of the kernels built from it and of
the kernels that use them; nothing else is removed, and an unchanged tree is left alone. Checked on a
small package tree with stand-in cache files, and with the cache numba writes for one small kernel of it
where numba chooses (NUMBA_CACHE_DIR, the __pycache__, its user-wide cache); each tree has its own stamp
(no timing)."""

import hashlib
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from headneck import compiled

FILES = {
    "consts.py": "SCALE = 2.0\n",
    "leaf.py": "from numba import njit\nfrom .consts import SCALE\n\n@njit(cache=True)\ndef twice(x):\n"
               "    return SCALE * x\n",
    "top.py": "from numba import njit\nfrom .leaf import twice\n\n@njit(cache=True)\ndef four(x):\n"
              "    return twice(twice(x))\n",
    "other.py": "from numba import njit\n\n@njit(cache=True)\ndef one():\n    return 1\n",
    "plain.py": "from .consts import SCALE\n\nVALUE = SCALE\n",  # imports a dependency, defines no kernel
    # a parenthesized import over several lines, and a module imported from a package
    "wide.py": "from numba import njit\nfrom .sub.helpers import (\n    half,\n    third,\n)\nfrom .sub import more\n\n"
               "@njit(cache=True)\ndef mix(x):\n    return half(x) + third(x) + more.ONE\n",
    "sub/__init__.py": "",
    "sub/helpers.py": "def half(x):\n    return x / 2\n\ndef third(x):\n    return x / 3\n",
    "sub/more.py": "ONE = 1.0\n",
}
CACHED = {"leaf": "leaf.twice-4.py311", "top": "top.four-4.py311", "other": "other.one-4.py311"}


def _tree(tmp_path, name="pkg"):
    root = tmp_path / name
    (root / "__pycache__").mkdir(parents=True)
    for name, text in FILES.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    (root / "__init__.py").write_text("")
    return root


def _fill_cache(root):
    for stem in CACHED.values():
        for ext in (".nbi", ".1.nbc"):
            (root / "__pycache__" / f"{stem}{ext}").write_bytes(b"stand-in")
    (root / "__pycache__" / "plain.cpython-311.pyc").write_bytes(b"not numba's")


def _present(root):
    return {k for k, stem in CACHED.items() if (root / "__pycache__" / f"{stem}.nbi").is_file()
            and (root / "__pycache__" / f"{stem}.1.nbc").is_file()}


def _edit(path, text):
    path.write_text(text)
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # a later mtime whatever the clock's step


def _compile_leaf(parent, name):
    """Import the stand-in package ``name`` from ``parent`` and run its kernel ``leaf.twice``: numba
    compiles it and writes its cache where numba chooses."""
    sys.path.insert(0, str(parent))
    importlib.invalidate_caches()
    try:
        assert importlib.import_module(f"{name}.leaf").twice(1.5) == 3.0
    finally:
        sys.path.remove(str(parent))
        for m in [m for m in sys.modules if m == name or m.startswith(f"{name}.")]:
            del sys.modules[m]


@pytest.fixture(autouse=True)
def _default_cache_dir(monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    yield
    monkeypatch.undo()
    from numba.core import config

    config.reload_config()  # numba's own kernels cache where they did before


def test_kernel_sources_follow_imports_through_kernel_files(tmp_path):
    root = _tree(tmp_path)
    deps = {k.name: sorted(p.relative_to(root).as_posix() for p in v) for k, v in compiled.kernel_sources(root).items()}
    assert deps == {"leaf.py": ["consts.py"], "top.py": ["consts.py", "leaf.py"], "other.py": [],
                    "wide.py": ["sub/__init__.py", "sub/helpers.py", "sub/more.py"]}


def test_the_package_jacobian_kernel_depends_on_the_kernels_it_imports_in_parentheses():
    deps = {k.relative_to(compiled._PACKAGE).as_posix(): {p.relative_to(compiled._PACKAGE).as_posix() for p in v}
            for k, v in compiled.kernel_sources().items()}
    assert "dynamics/_compiled.py" in deps["dynamics/_compiled_jacobian.py"]
    # the reduced solve's own module (moved out of _compiled.py) under the kernels that call it
    for caller in ("dynamics/_compiled_rhs.py", "dynamics/_compiled_jacobian.py",
                   "simulation/tree_response_kernels.py"):
        assert "dynamics/_compiled_solve.py" in deps[caller], caller


def test_a_changed_source_clears_the_cache_of_the_kernels_that_use_it(tmp_path):
    root = _tree(tmp_path)
    _fill_cache(root)
    assert {p.name for p in compiled.check_kernel_cache(root)} == {"leaf.py", "top.py", "other.py",
                                                                     "wide.py"}  # no stamp yet
    assert _present(root) == set()
    assert (root / "__pycache__" / "plain.cpython-311.pyc").is_file()  # Python's own cache stays

    _fill_cache(root)
    assert compiled.check_kernel_cache(root) == [] and _present(root) == set(CACHED)  # nothing changed

    _edit(root / "plain.py", FILES["plain.py"] + "OTHER = 1\n")  # no kernel depends on it
    assert compiled.check_kernel_cache(root) == [] and _present(root) == set(CACHED)

    (root / "leaf.py").touch()  # the same text, a new modification time
    os.utime(root / "leaf.py", ns=(0, (root / "leaf.py").stat().st_mtime_ns + 2 * 10**9))
    assert compiled.check_kernel_cache(root) == [] and _present(root) == set(CACHED)

    _edit(root / "consts.py", "SCALE = 3.0\n")  # a constant two kernels freeze
    assert {p.name for p in compiled.check_kernel_cache(root)} == {"leaf.py", "top.py"}
    assert _present(root) == {"other"}

    _fill_cache(root)
    _edit(root / "leaf.py", FILES["leaf.py"] + "\n# edited\n")  # a kernel called from top.py
    assert {p.name for p in compiled.check_kernel_cache(root)} == {"leaf.py", "top.py"}
    assert _present(root) == {"other"}

    _edit(root / "sub" / "helpers.py", FILES["sub/helpers.py"] + "\n# edited\n")  # imported in parentheses
    assert [p.name for p in compiled.check_kernel_cache(root)] == ["wide.py"]


def test_with_numba_cache_dir_the_stamp_and_the_cleared_files_are_there(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    user = tmp_path / "numba_cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(user))
    (sub,) = {compiled._cache_dir(k) for k in compiled.kernel_sources(root)}
    assert sub.parent == user and sub.name == f"pkg_{hashlib.sha1(str(root).encode()).hexdigest()}"
    (sub / f"{CACHED['other']}.nbi").write_bytes(b"stand-in")
    compiled.check_kernel_cache(root)
    assert (sub / compiled.STAMP).is_file() and not (sub / f"{CACHED['other']}.nbi").exists()
    assert not (root / "__pycache__" / compiled.STAMP).exists()


def test_with_numba_cache_dir_each_tree_has_its_own_stamp(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba_cache"))
    a, b = _tree(tmp_path / "A"), _tree(tmp_path / "B")
    for root in (a, b):
        compiled.check_kernel_cache(root)
        (compiled._cache_dir(root / "leaf.py") / f"{CACHED['leaf']}.nbi").write_bytes(b"stand-in, SCALE = 2")
    for root in (b, a):  # B's stamp must not stand for A's cache
        _edit(root / "consts.py", "SCALE = 3.0\n")
        assert {p.name for p in compiled.check_kernel_cache(root)} == {"leaf.py", "top.py"}
        assert not (compiled._cache_dir(root / "leaf.py") / f"{CACHED['leaf']}.nbi").exists()


def test_with_the_package_directory_unwritable_the_user_wide_cache_is_cleared(tmp_path, monkeypatch):
    root = _tree(tmp_path, "hn_stand_in_user_wide")
    (root / "__pycache__").rmdir()
    (root / "__pycache__").write_text("a file: numba can make no cache folder here")
    user_wide = tmp_path / "xdg" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", str(user_wide.parent))
    compiled.check_kernel_cache(root)
    _compile_leaf(tmp_path, root.name)
    (written,) = user_wide.rglob("leaf.twice-*.nbi")  # numba's own choice: its user-wide cache
    assert written.parent == compiled._cache_dir(root / "leaf.py")
    _edit(root / "consts.py", "SCALE = 3.0\n")
    assert {p.name for p in compiled.check_kernel_cache(root)} == {"leaf.py", "top.py"}
    assert not written.exists() and (written.parent / compiled.STAMP).is_file()


def test_no_writable_cache_location_raises_nothing(tmp_path, monkeypatch):
    root = _tree(tmp_path)
    (root / "__pycache__").rmdir()
    for blocked in ("__pycache__", "xdg", "numba_cache"):  # files where folders would go
        (root / blocked).write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(root / "xdg"))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(root / "numba_cache"))
    assert compiled._cache_dir(root / "leaf.py") is None
    assert compiled.check_kernel_cache(root) == []


def test_a_numba_without_the_expected_cache_locators_raises_nothing(tmp_path, monkeypatch):
    """The check reads numba's internal cache locators (numba.core.caching): a numba release that renamed
    them leaves the cache as it is instead of failing the import of every command."""
    from numba.core import caching

    root = _tree(tmp_path)
    monkeypatch.delattr(caching, "UserProvidedCacheLocator")
    assert compiled.check_kernel_cache(root) == []


def test_through_a_symbolic_link_the_package_cache_is_where_numba_puts_it(tmp_path):
    link = tmp_path / "link"
    link.symlink_to(Path(compiled.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": str(link), "NUMBA_CACHE_DIR": str(tmp_path / "numba_cache")}
    env.pop(compiled.ENV, None)
    code = ("import json; from pathlib import Path; from headneck import compiled; compiled.check_kernel_cache()\n"
            "from headneck.dynamics import _compiled as m\n"
            "ours = str(compiled._cache_dir(Path(m.__file__)))\n"
            "print(json.dumps([m.__file__, m.jac_kernel._cache._cache_path, ours]))")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True,
                         check=True)
    file, numba_dir, ours = json.loads(out.stdout.splitlines()[-1])
    assert file.startswith(str(link)) and ours == numba_dir  # numba names the folder from the unresolved path
    package = str(link / "headneck")
    stamp = tmp_path / "numba_cache" / f"headneck_{hashlib.sha1(package.encode()).hexdigest()}" / compiled.STAMP
    assert stamp.is_file()
