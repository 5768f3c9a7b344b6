"""The one switch of the compiled (numba) kernels: :func:`enabled` is True when numba imports and
``HEADNECK_NO_NUMBA`` is unset (or "" / "0") and no :func:`numpy_twins` block is active. Every compiled
twin (muscles, dynamics, outputs) asks here; with it off every computation takes its numpy twin.

The short-case rule (:func:`too_short_to_compile`, applied by
:func:`headneck.simulation.run.simulate_file`, i.e. ``headneck simulate``): a single case whose span
is at most :data:`SHORT_SPAN` with at most :data:`SHORT_SAMPLES` output samples runs on the numpy
twins, because numba's one-time set-up in a process (importing numba and loading the kernels from its
cache: 0.4-0.9 s, measured by ``experiments/benchmark_startup.py`` before :mod:`headneck.kernel_loading` made the
loads cheaper) costs more than the compiled kernels save on so little work
(a 3 ms case: 0.07-0.14 s compiled against 0.22-0.32 s numpy, in one process on this 2-core machine
at load 4-5). The twins give the same numbers (``tests/test_twins.py``; the rule's own test compares
both runs of a short case). ``HEADNECK_NO_NUMBA=0`` turns the rule off (compiled kernels always).
"""

from __future__ import annotations

import ast
import contextlib
import contextvars
import gc
import hashlib
import json
import os
import re
from pathlib import Path

__all__ = ["enabled", "ENV", "TWINS", "JIT", "lazy_kernel", "bind_helpers", "numpy_twins", "too_short_to_compile",
           "SHORT_SPAN", "SHORT_SAMPLES", "check_kernel_cache", "kernel_sources", "pause_gc", "resume_gc"]

#: environment variable that turns the compiled kernels off (any value but "" and "0"); "0" also turns
#: the short-case rule off
ENV = "HEADNECK_NO_NUMBA"

#: the longest span [s] of a case the short-case rule runs on the numpy twins (break-even measured
#: between 10 and 20 ms for the example case; see the module docstring)
SHORT_SPAN = 0.005
#: ... and the most output samples (the numpy twin of the outputs costs ~2 ms per sample)
SHORT_SAMPLES = 101

#: numba options of the compiled kernels: cached on disk, IEEE arithmetic, numpy's error model
JIT = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

#: depth of the numpy_twins() blocks active in this thread (or asyncio task): a context variable, so a
#: block in one thread does not switch the compiled kernels off for the others
_numpy_only = contextvars.ContextVar("headneck_numpy_twins", default=0)
_lazy = {}  # (module, name) -> compiled kernel
_gc_paused = False  # pause_gc() disabled the collector


def enabled():
    """True when the compiled kernels are to be used (read at each call, so tests may set the variable)."""
    if _numpy_only.get() or os.environ.get(ENV, "") not in ("", "0"):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    if not _cache_checked:
        check_kernel_cache()
    if not _loading_set:
        _set_loading()
    return True


def _set_loading():
    """The cheaper load of numba's cached kernels (:mod:`headneck.kernel_loading`), once per process, and
    :func:`resume_gc` when numba starts compiling a kernel."""
    global _loading_set
    from . import kernel_loading

    _loading_set = True
    kernel_loading.install()
    kernel_loading.on_compile(resume_gc)


def pause_gc():
    """Disable the cyclic garbage collector until numba compiles a kernel or :func:`resume_gc` (``headneck
    simulate`` as the program, :func:`headneck.cli.main.main`): a run from numba's cache makes only objects that
    live to the end or ~2,000 objects of cyclic garbage, while a compilation makes millions (a cold cache:
    2.3 million, peak RSS 567 -> 985 MB with the collector off throughout). Returns True when it paused it (it
    was enabled)."""
    global _gc_paused
    if not gc.isenabled():
        return False
    gc.disable()
    _gc_paused = True
    return True


def resume_gc():
    """Enable the collector again if :func:`pause_gc` disabled it (and nothing enabled it since)."""
    global _gc_paused
    if _gc_paused:
        _gc_paused = False
        gc.enable()


@contextlib.contextmanager
def numpy_twins(active=True):
    """Inside the block (when ``active``), :func:`enabled` is False in the calling thread (other threads
    are not affected): what is built there (systems, muscle sets, output plans) takes the numpy twins,
    and keeps them after the block."""
    token = _numpy_only.set(_numpy_only.get() + bool(active))
    try:
        yield
    finally:
        _numpy_only.reset(token)


def lazy_kernel(source, namespace, helpers=(), inline=False, prepare=None):
    """``source`` compiled with numba (:data:`JIT`) on first use, or None when :func:`enabled` is False
    (so a module defines its kernels without importing numba). ``helpers`` are the names of the
    module-level functions ``source`` calls; they are compiled too and rebound in ``namespace`` (the
    module's ``globals()``, :func:`bind_helpers`), with ``inline`` inlined into their callers by numba
    (``inline="always"``: the array views a per-sample helper takes then cost no reference counts; the same
    arithmetic). Every kernel of a module passes the same ``inline`` (a helper is compiled once, for the
    first). The helpers are bound, after ``prepare()`` when given (what else the kernel's globals need),
    only when numba compiles ``source`` (its cache missed): a kernel loaded from numba's cache needs none
    of them, and each helper's dispatcher costs ~0.15 ms in a fresh process."""
    if not enabled():
        return None
    key = (source.__module__, source.__name__)
    fn = _lazy.get(key)
    if fn is None:
        from numba import njit

        def bind():
            if prepare is not None:
                prepare()
            bind_helpers(namespace, helpers, inline)

        fn = njit(**JIT)(source)
        if not _bind_on_compile(fn, bind):
            bind()
        _lazy[key] = fn
    return fn


def bind_helpers(namespace, helpers, inline=False):
    """Compile the functions named ``helpers`` of ``namespace`` with numba (:data:`JIT`; ``inline``:
    ``inline="always"``) and rebind them there; a name already compiled is left as it is."""
    from numba import njit

    options = dict(JIT, inline="always") if inline else JIT
    for name in helpers:
        if not hasattr(namespace[name], "py_func"):
            namespace[name] = njit(**options)(namespace[name])


def _bind_on_compile(fn, bind):
    """Call ``bind()`` before numba first compiles the dispatcher ``fn`` (not when it loads from the
    cache), by wrapping its compiler's ``compile``; False when this numba's dispatcher has none (then
    the caller binds now)."""
    compiler = getattr(fn, "_compiler", None)
    compile_ = getattr(compiler, "compile", None)
    if compile_ is None:
        return False

    def compile(*args, **kwargs):
        bind()
        return compile_(*args, **kwargs)

    compiler.compile = compile
    return True


# --------------------------------------------------------------------------------------------
# The source stamp of numba's on-disk cache
# --------------------------------------------------------------------------------------------

#: the stamp's file name, in the folder where numba caches the kernels of the package's own directory
#: (:func:`_cache_dir` of its ``__init__.py``: its ``__pycache__``, or a folder of ``NUMBA_CACHE_DIR`` or
#: of numba's user-wide cache named after the tree's path), so each source tree has its own
STAMP = "headneck-numba-sources.json"
#: the package's directory as numba sees it: the path it was imported under (numba names its cache
#: folders from ``os.path.abspath`` of a kernel's file, symbolic links not resolved)
_PACKAGE = Path(os.path.abspath(__file__)).parent
_KERNEL_MARK = re.compile(rb"\bnjit\b|\blazy_kernel\(")
_cache_checked = False
_loading_set = False  # kernel_loading.install() tried


def _package_files(root):
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _stat_fingerprint(files):
    h = hashlib.sha256()
    for p in files:
        st = p.stat()
        h.update(f"{p}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def _imports(path, root):
    """The package files a module imports from (relative imports, parsed with :mod:`ast` so that a
    parenthesized one over several lines counts: ``from .x import y`` gives x.py, or y.py when y is a
    module; ``from . import y`` gives y.py)."""
    try:
        tree = ast.parse(path.read_bytes(), filename=str(path))
    except (SyntaxError, ValueError):  # not Python numba could compile from either
        return set()
    out = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or not node.level:
            continue
        base = path.parent
        for _ in range(node.level - 1):
            base = base.parent
        target = base.joinpath(*node.module.split(".")) if node.module else base
        candidates = [target.with_suffix(".py"), target / "__init__.py"]
        for alias in node.names:
            candidates += [target / f"{alias.name}.py", target / alias.name / "__init__.py"]
        out.update(c for c in candidates if c.is_file() and root in c.parents)
    return out


def kernel_sources(root=None):
    """The package's files whose code numba compiles, each with the package files it depends on:
    ``{kernel file: files}``. A kernel file defines kernels (``njit`` or :func:`lazy_kernel`; this
    module, which only holds the options, is not one); its dependencies are the package modules it
    imports from, followed through the other kernel files (a compiled kernel freezes the helpers and
    module constants it uses, whichever file they are in)."""
    root = Path(root) if root is not None else _PACKAGE
    here = Path(__file__).resolve()
    kernels = [p for p in _package_files(root) if p.resolve() != here and _KERNEL_MARK.search(p.read_bytes())]
    direct = {k: {d for d in _imports(k, root) if d.resolve() != here} for k in kernels}
    out = {}
    for k in kernels:
        deps, todo = set(), [k]
        while todo:
            for d in direct.get(todo.pop(), ()):
                if d not in deps and d != k:
                    deps.add(d)
                    todo.append(d)
        out[k] = deps
    return out


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _cache_dir(path):
    """The folder numba caches the kernels defined in ``path`` in (a :class:`pathlib.Path`), or None
    when it can cache them nowhere: the first of numba's own locators (``numba.core.caching``) that can
    write, in numba's order: ``NUMBA_CACHE_DIR``'s folder for the file's directory when set, the
    directory's ``__pycache__``, numba's user-wide cache (``~/.cache/numba/...``, used when the package
    directory is not writable). Like numba, it creates the folder."""
    from numba.core import caching, config

    config.reload_config()  # NUMBA_CACHE_DIR as numba's compiler reads it
    for locator in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator, caching.UserWideCacheLocator):
        found = locator.from_function(_cache_dir, os.path.abspath(path))
        if found is not None:
            return Path(found.get_cache_path())
    return None


def check_kernel_cache(root=None):
    """Clear the numba cache of the package's kernels whose sources changed since it was written.

    numba invalidates a cached kernel when its own file changes, not when a kernel or constant it
    uses from another file does (after a ``git pull`` that raised ``NRT_adapt_ndarray_to_python
    'descr' is NULL``). A stamp (:data:`STAMP`, one per source tree and cache location) holds a SHA-256
    of each file of :func:`kernel_sources` (and of :data:`JIT`); the cache files (``*.nbi``, ``*.nbc``)
    of every kernel file that changed or depends on a changed file are removed from the folder numba
    uses for it (:func:`_cache_dir`: ``NUMBA_CACHE_DIR``, the ``__pycache__``, or numba's user-wide
    cache when the package directory is not writable), so those kernels compile afresh on first use
    (all of them when there is no stamp yet), and the stamp is rewritten. Cheap when nothing changed:
    the package files' sizes and modification times are compared first (~3 ms); only then are the
    sources read. Run once per process by :func:`enabled`. Where numba can cache nowhere there is
    nothing to clear; a stamp or cache file that cannot be read, written or removed is skipped
    (nothing raises).

    Parameters
    ----------
    root : str or pathlib.Path, optional
        The package directory (default: this package's).

    Returns
    -------
    list of pathlib.Path
        The kernel files whose cache was cleared (empty when none).
    """
    global _cache_checked
    if root is None:
        _cache_checked = True
    root = Path(os.path.abspath(root)) if root is not None else _PACKAGE
    try:
        home = _cache_dir(root / "__init__.py")
        if home is None:  # numba can write no cache for this tree
            return []
        stamp = home / STAMP
        fingerprint = _stat_fingerprint(_package_files(root))
        old = json.loads(stamp.read_text()) if stamp.is_file() else {}
        if old.get("files") == fingerprint:
            return []
        sources = kernel_sources(root)
        digests = {str(p.relative_to(root)): _digest(p) for p in set(sources).union(*sources.values())}
        digests["<JIT>"] = hashlib.sha256(repr(sorted(JIT.items())).encode()).hexdigest()
        before = old.get("sources") if isinstance(old.get("sources"), dict) else {}
        changed = {k for k, v in digests.items() if before.get(k) != v}
        stale = [k for k, deps in sources.items()
                 if "<JIT>" in changed or {str(p.relative_to(root)) for p in (k, *deps)} & changed]
        for k in stale:
            d = _cache_dir(k)
            for cached in (*d.glob(f"{k.stem}.*.nbi"), *d.glob(f"{k.stem}.*.nbc")) if d else ():
                cached.unlink(missing_ok=True)
        tmp = stamp.with_name(f"{stamp.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"files": fingerprint, "sources": digests}, indent=0) + "\n")
        os.replace(tmp, stamp)  # a process starting meanwhile reads the old stamp or the new one
        return sorted(stale)
    except (OSError, ValueError, ImportError, AttributeError, TypeError):  # unwritable, a damaged stamp, no numba,
        # or a numba whose internal locators (numba.core.caching) changed: the cache as it is
        return []


def too_short_to_compile(span, n_samples):
    """The short-case rule: True when a case of this span [s] and this many output samples is not
    worth numba's set-up in a fresh process (see the module docstring); always False with
    ``HEADNECK_NO_NUMBA=0``."""
    if os.environ.get(ENV, "") == "0":
        return False
    return span <= SHORT_SPAN and n_samples <= SHORT_SAMPLES


#: Every compiled kernel and its numpy twin (the reference it is tested against: one parametrized test,
#: tests/test_twins.py, checks each pair on random states, values and partials). Names are dotted paths
#: (strings, so that this base module imports nothing); a new compiled kernel is registered here.
TWINS = {
    "headneck.dynamics.kernels.body_jacobians": "headneck.dynamics.snapshot.body_jacobians_numpy",
    "headneck.dynamics.kernels.body_placements": "headneck.dynamics.snapshot.body_placements_numpy",
    "headneck.dynamics.kernels.frame_placements": "headneck.dynamics.snapshot.frame_placements_numpy",
    "headneck.dynamics.kernels.path_geometry": "headneck.dynamics.partials.line_geometry",
    "headneck.dynamics.kernels.bushing_torques": "headneck.forces.bushings.Bushings.torques_numpy",
    "headneck.dynamics.kernels.bushing_partials": "headneck.forces.bushings.Bushings.partials_numpy",
    "headneck.dynamics.kernels.muscle_forces": "headneck.forces.muscles.Muscles.path + MuscleSet.evaluate",
    "headneck.dynamics.kernels.line_partials": "headneck.dynamics.partials.LinePaths.weighted_hessian",
    "headneck.dynamics.kernels.point_stiffness": "headneck.dynamics.partials.fixed_force_stiffness_numpy",
    "headneck.dynamics.kernels.muscle_block": "headneck.forces.muscles.Muscles.block_numpy",
    "headneck.dynamics.kernels.fused_forces": "headneck.dynamics.system.HeadNeckSystem.generalized_forces_generic",
    "headneck.dynamics.kernels.fused_rhs": "headneck.dynamics.system.HeadNeckSystem.rhs_generic",
    "headneck.dynamics.kernels.fused_jacobian": "headneck.dynamics.system.HeadNeckSystem.jacobian_generic",
    "headneck.dynamics.kernels.fused_kept_rhs": "headneck.dynamics.system.HeadNeckSystem.rhs_generic",
    "headneck.muscles._numba.evaluate_millard": "headneck.muscles.millard.Millard2012._evaluate_numpy",
    "headneck.muscles._numba.tendon_force_millard": "headneck.muscles.millard.Millard2012._evaluate_numpy",
    "headneck.muscles._numba.activation_rate": "headneck.muscles.millard.Millard2012._activation_rate_numpy",
    "headneck.forces.bushings.block_kernel": "headneck.forces.bushings.bushing_moment + wall_numpy",
    "headneck.simulation.neck_signals.signals_kernel": "headneck.simulation.neck_signals.signals_numpy",
    "headneck.simulation.tree_dynamics.kinematics_kernel": "headneck.simulation.tree_dynamics.RevoluteTree.numpy",
    "headneck.simulation.tree_dynamics.frames_kernel": "headneck.simulation.tree_dynamics.RevoluteTree.frames_numpy",
    "headneck.simulation.tree_dynamics.mass_matrix_kernel":
        "headneck.simulation.tree_dynamics.RevoluteTree.mass_matrix_numpy",
    "headneck.simulation.tree_dynamics.rnea_kernel": "headneck.simulation.tree_dynamics.RevoluteTree.rnea_numpy",
    "headneck.simulation.tree_dynamics.reduced_mass_matrix_kernel":
        "headneck.simulation.tree_dynamics.RevoluteTree.reduced_mass_matrix_numpy",
    "headneck.simulation.tree_dynamics.accelerated_kernel":
        "headneck.simulation.tree_dynamics.RevoluteTree.accelerated_numpy",
    "headneck.metrics.filters.biquad_kernel": "headneck.metrics.filters._biquad_python",
    "headneck.simulation.tree_dynamics.passes_kernel": "headneck.simulation.tree_dynamics.RevoluteTree.passes_numpy",
    "headneck.simulation.tree_dynamics.response_signals_kernel":
        "headneck.simulation.tree_dynamics.RevoluteTree.response_signals_numpy",
}
