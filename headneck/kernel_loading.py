"""Loading numba's cached kernels without parsing their linking bitcode or refreshing numba's registries (fixed
costs of every process).

numba caches a kernel as its machine code (an ELF object) together with the LLVM bitcode of the whole
optimized module, which it keeps only so that a kernel compiled *later* can link the cached one into its own
code. On a load from the cache, numba 0.59-0.68 (``numba.core.codegen.CPUCodeLibrary._unserialize``) parses
that bitcode at once and walks every function in it from Python to note which symbols the library defines.
For the package's kernels that is ~80 % of a load: a fresh ``headneck simulate`` spent 0.10 s of its 0.26 s
of cache loads outside numba's own first-load set-up, 0.021 s with this module (car pulse, 12 kernels;
measured 2026-12-17 by loading the same cache both ways in alternated fresh processes); the solver Jacobian's
kernel alone, which a case loads at its first Jacobian, 0.027-0.030 s against ~0.006 s.

:func:`install` replaces that step for object-code cache entries with two cheaper ones that give numba the
same state:

- the defined symbols are read from the object's own ELF symbol table (:func:`defined_symbols`: every
  function and data symbol with a section; for every cached library of the package the set equals the one
  numba derives from the bitcode, which ``HEADNECK_KERNEL_LOADING=check`` verifies at each load);
- the bitcode is kept as bytes and parsed only if a kernel compiled later links against this library
  (``CPUCodeLibrary._get_module_for_linking``), which numba then does exactly as before.

Second, a load of one of the package's own njit kernels (a function of the ``headneck`` package) from the cache no
longer refreshes numba's whole CPU target context first
(``numba.core.caching.Cache.load_overload`` calls ``target_context.refresh()``: the first time in a process it
imports ~100 modules of numba's implementations, installs their registries and refreshes the typing context,
0.12-0.14 s of CPU, ~12 % of a ``headneck simulate`` process). A loaded kernel needs of that only numba's runtime
(NRT), which :func:`_defer_refresh`'s load initializes (``rtsys.initialize``, the refresh's own first step): the
object code, its symbols and environments come from the cache entry, and the C helpers and math functions it
calls are registered when the context is created. The package's kernels are plain njit functions called with
arrays and scalars, for which the registries serve only compiling, and numba's compiler refreshes the context
itself before every compilation (``numba.core.compiler.CompilerBase``), so a kernel compiled later in the process
sees the same state as before. Other libraries' cache entries keep numba's own load: a ``@vectorize`` ufunc builds
its wrapper after the load from the registries, and a cached ``@cfunc`` passed to a kernel needs the typeof
registrations the refresh imports (found by review, 2026-12-17).

The machine code, its relocation and the kernels' results are untouched (the same bytes reach the same
LLVM calls). Anything unexpected falls back to numba's own load: a numba outside :data:`TESTED` or
without the internals used here (then :func:`install` does nothing), an entry that is not object code or
not a well-formed 64-bit little-endian ELF object with symbols (other platforms, a damaged file). The
functions replaced are the same in numba 0.59-0.68's source; the symbol sets were compared on every cached
kernel of the package with numba 0.68.1 (LLVM 22) only.

Once installed (by :func:`headneck.compiled.enabled`, the first time a compiled path asks), the first step
applies to every numba cache entry this process loads, the package's or any other library's; the second to the
package's own. ``HEADNECK_KERNEL_LOADING``
(read when it is installed): ``0`` (or ``off``, ``false``, ``no``) leaves numba's loading as it is; ``check``
also parses each entry's bitcode and raises :class:`RuntimeError` if its symbols (less private-linkage ones,
which no lookup can reach) differ from the object's (tests).
"""

from __future__ import annotations

import os
import struct

__all__ = ["install", "installed", "defined_symbols", "lazy_loads", "on_compile", "ENV", "TESTED"]

#: environment variable: "0" leaves numba's loading as it is; "check" verifies each load against the bitcode
ENV = "HEADNECK_KERNEL_LOADING"
#: numba versions (major, minor) whose ``CPUCodeLibrary._unserialize`` this module reproduces (read in
#: numba 0.59-0.68's ``numba/core/codegen.py``; run and tested with 0.68.1)
TESTED = ((0, 59), (0, 69))

_installed = False
#: how many cache entries this process has loaded the cheaper way (for tests and benchmarks)
lazy_loads = 0

#: ELF symbol types kept: STT_OBJECT (1) and STT_FUNC (2), as numba keeps the module's functions and globals
_KEPT_TYPES = (1, 2)


def _mode():
    """:data:`ENV` read: "off" ("0", "off", "false", "no"), "check", or "on" (unset, empty or anything else)."""
    value = os.environ.get(ENV, "").strip().lower()
    return "off" if value in ("0", "off", "false", "no") else "check" if value == "check" else "on"


def installed():
    """True when :func:`install` has replaced numba's load in this process."""
    return _installed


def defined_symbols(obj):
    """The names of the symbols an ELF object defines (functions and data with a section), a set of str;
    None when ``obj`` is not a well-formed 64-bit little-endian ELF object with a symbol table that defines
    something (then numba's own load runs).

    Parameters
    ----------
    obj : bytes
        The object code numba cached (the ``.text`` etc. of one kernel's library).
    """
    if len(obj) < 64 or obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
        return None
    try:
        return _symbols(obj) or None
    except (struct.error, ValueError, IndexError, UnicodeDecodeError):  # a damaged object
        return None


def _symbols(obj):
    shoff, = struct.unpack_from("<Q", obj, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
    if shentsize != 64 or shnum == 0 or shoff + shnum * 64 > len(obj):
        return None
    sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + 64 * i) for i in range(shnum)]
    names = set()
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind != 2 or entsize != 24 or link >= shnum or offset + size > len(obj):  # SHT_SYMTAB, Elf64_Sym
            continue
        str_offset, str_size = sections[link][4], sections[link][5]
        strings = obj[str_offset:str_offset + str_size]
        for i in range(1, size // 24):  # entry 0 is the null symbol
            name, info, _, shndx = struct.unpack_from("<IBBH", obj, offset + 24 * i)
            if shndx != 0 and (info & 0xF) in _KEPT_TYPES:  # defined (not SHN_UNDEF), a function or data
                names.add(strings[name:strings.index(b"\0", name)].decode())
    return names


def _bitcode_symbols(module, linkage):
    """numba's own set (``JitEngine._load_defined_symbols``): the module's defined functions and globals, less
    those of private linkage (LLVM writes them into the object as local labels without a symbol, e.g. the
    ``switch.table.*`` of a lookup table; no name lookup can reach them, so numba's set holds them to no use)."""
    return {g.name for group in (module.functions, module.global_variables) for g in group
            if not g.is_declaration and g.linkage != linkage.private}


def install():
    """Replace numba's load of object-code cache entries by the cheaper one of this module (once per process;
    see the module docstring). Returns True when it is in place."""
    global _installed
    if _installed:
        return True
    if _mode() == "off":
        return False
    try:
        import numba
        from llvmlite import binding as ll
        from numba.core import codegen
    except ImportError:
        return False
    try:
        version = tuple(int(v) for v in numba.__version__.split(".")[:2])
    except ValueError:
        return False
    library = getattr(codegen, "CPUCodeLibrary", None)
    needed = ("_unserialize", "_get_module_for_linking", "enable_object_caching", "_set_compiled_object",
              "_finalize_final_module")
    if not (TESTED[0] <= version < TESTED[1]) or library is None or not all(hasattr(library, n) for n in needed):
        return False
    numba_unserialize = library._unserialize.__func__
    numba_linking = library._get_module_for_linking

    def _unserialize(cls, codegen_, state):
        name, kind, data = state
        if kind != "object" or not (isinstance(data, tuple) and len(data) == 2):
            return numba_unserialize(cls, codegen_, state)
        object_code, bitcode = data
        symbols = defined_symbols(object_code)
        engine = getattr(codegen_, "_engine", None)
        if symbols is None or not isinstance(getattr(engine, "_defined_symbols", None), set):
            return numba_unserialize(cls, codegen_, state)
        if _mode() == "check":
            parsed = _bitcode_symbols(ll.parse_bitcode(bitcode), ll.Linkage)
            if parsed != symbols:
                raise RuntimeError(f"headneck.kernel_loading: the ELF symbols of {name} differ from its bitcode's "
                                   f"(only in the bitcode: {sorted(parsed - symbols)[:5]}, only in the object: "
                                   f"{sorted(symbols - parsed)[:5]})")
        self = codegen_.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._headneck_bitcode = bitcode  # parsed by _get_module_for_linking if ever linked into another kernel
        self._finalize_final_module()
        engine._defined_symbols |= symbols
        global lazy_loads
        lazy_loads += 1
        return self

    def _get_module_for_linking(self):
        bitcode = self.__dict__.pop("_headneck_bitcode", None)
        if bitcode is not None and self._shared_module is None:
            self._shared_module = ll.parse_bitcode(bitcode)
        return numba_linking(self)

    library._unserialize = classmethod(_unserialize)
    library._get_module_for_linking = _get_module_for_linking
    _defer_refresh()
    _installed = True
    return True


def _defer_refresh():
    """A cache load of one of the package's own njit kernels initializes numba's runtime only, not its whole
    target context (module docstring, second step); nothing is changed when numba's ``Cache.load_overload`` or
    its pieces are not as read."""
    try:
        from numba.core import caching
        from numba.core.cpu import CPUContext
        from numba.core.runtime import rtsys
    except ImportError:
        return
    cache = getattr(caching, "Cache", None)
    function_cache = getattr(caching, "FunctionCache", None)
    if cache is None or function_cache is None or not all(
            hasattr(cache, n) for n in ("load_overload", "_load_overload", "_guard_against_spurious_io_errors")):
        return
    numba_load = cache.load_overload

    def load_overload(self, sig, target_context):
        if not (type(self) is function_cache and type(target_context) is CPUContext and _own(self)):
            return numba_load(self, sig, target_context)  # anything else (a ufunc, another target) as numba does
        rtsys.initialize(target_context)  # what CPUContext.refresh does first; idempotent
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    cache.load_overload = load_overload


def _own(cache):
    """True when the numba cache ``cache`` is of a function defined in the ``headneck`` package."""
    module = getattr(getattr(cache, "_py_func", None), "__module__", None) or ""
    return module == "headneck" or module.startswith("headneck.")


_compile_callbacks = []


def on_compile(callback):
    """Call ``callback()`` each time numba starts compiling a kernel in this process (numba's
    ``numba:compile`` event, which a load from the cache does not raise); once per callback."""
    if callback in _compile_callbacks:
        return
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev):
            callback()

        def on_end(self, ev):
            pass

    event.register("numba:compile", _Listener())
    _compile_callbacks.append(callback)
