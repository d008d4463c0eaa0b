"""numba's start-up, made cheap: cached kernels load without numba's registries, and
loading those skips numba's BLAS probe.

Why: numba's first dispatch in a process loads its CPU target's registries (numba.core.cpu.
CPUContext.load_additional_registries and the typing context's: every lowering and typing
template numba has), even when the kernel only comes from the on-disk cache
(numba.core.caching.Cache.load_overload refreshes the context "to ensure it is
initialized"). That is 0.13-0.18 s of a 2-core machine, most of what the compiled kernels
cost a process beyond `import numba`, for code that is already machine code. And one of
the registries, numba.np.arraymath, probes at import time whether BLAS is available by
importing scipy.linalg.cython_blas, which pulls in scipy._lib's array-API layer,
numpy.f2py and charset_normalizer: another 0.2-0.3 s. rigc's kernels use no BLAS.

How:
- `njit(**options)` is numba.njit(cache=True, **options) for rigc's kernels, whose cache
  loads a cached kernel without the registries: a cached kernel needs only numba's
  runtime (NRT, initialized here, cheap) to be linked and called. Measured: rigc's LBS
  kernel's first call 0.08 s after `import numba` instead of 0.16 s, with the same
  results (tests/test_numba_start.py runs every kernel family first in a fresh process).
  On a cache miss (a first run, a changed kernel) the registries are loaded before numba
  compiles, as its first dispatch would have loaded them. Only rigc's own dispatchers are
  changed; other numba code in the process behaves as numba alone would.
- `load_registries()` loads them under numba's compiler lock while a meta-path finder
  makes `import scipy.linalg` (or `import scipy`, whichever is not imported yet) fail in
  this thread only, so the probe answers "no BLAS" at once; the finder is removed in
  `finally`. The probe's answer only chooses how numba compiles np.correlate and
  np.convolve; every BLAS-backed function (np.dot, @, np.linalg) checks for scipy again
  when a kernel using it is compiled, and so still finds it. A process that has already
  imported scipy.linalg, or whose registries are loaded already, is left as it is. Other
  threads importing scipy meanwhile are not affected: the finder answers only the loading
  thread.

Where numba's internals differ from the version this was written against (numba 0.68:
Cache._load_overload and _guard_against_spurious_io_errors, Dispatcher._cache), `njit`
leaves the dispatcher as numba made it.
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager
from functools import partial
from importlib.abc import MetaPathFinder
from types import ModuleType

BLAS_PROBE = "scipy.linalg.cython_blas"  # what numba.np.arraymath imports to probe BLAS
REGISTRY_MARK = "numba.np.arraymath"  # imported once numba's CPU registries are loaded


def load_numba() -> ModuleType:
    """Import numba and start its runtime (NRT), which cached kernels call into; returns the
    numba module. Cheap when done before. The registries are left to load_registries."""
    # Threads that wait at a barrier sleep instead of spinning, unless the user chose: on a
    # shared machine spinning threads take the cores the other thread needs to reach the
    # barrier (bench_flesh, rigc.kernels.flesh_jit's 2 threads on a loaded 2-core machine:
    # 48-100 ms a frame spinning, 12-15 passive, 13-14 on one thread). Read when numba's
    # OpenMP pool starts, which every rigc kernel module reaches through here first.
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    import numba
    from numba.core.registry import cpu_target
    from numba.core.runtime import rtsys

    rtsys.initialize(cpu_target.target_context)  # idempotent, under numba's compiler lock
    return numba


def load_registries() -> None:
    """Load numba's CPU registries without the BLAS probe's scipy import (see the module
    docstring); nothing if they are loaded already."""
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.registry import cpu_target

    with global_compiler_lock:  # no other thread compiles (or loads registries) meanwhile
        if REGISTRY_MARK not in sys.modules:
            with _hidden(_first_absent(BLAS_PROBE)):
                cpu_target.target_context.refresh()


def njit(**options):
    """numba.njit(cache=True, **options), for rigc's kernels: a cached kernel loads without
    numba's registries, a cache miss loads them (load_registries) before numba compiles."""
    numba = load_numba()

    def decorate(function):
        dispatcher = numba.njit(**({"cache": True} | options))(function)
        cache = getattr(dispatcher, "_cache", None)
        if all(hasattr(cache, name) for name in ("_load_overload",
                                                  "_guard_against_spurious_io_errors")):
            cache.load_overload = partial(_load_cached, cache)
        return dispatcher

    return decorate


def _load_cached(cache, sig, target_context):
    """numba's Cache.load_overload without its context refresh: the cached kernel for
    `sig`, or None (numba then compiles it, after load_registries)."""
    load_numba()
    found = None  # also when the guard swallows a spurious I/O error (numba's own rule)
    with cache._guard_against_spurious_io_errors():
        found = cache._load_overload(sig, target_context)
    if found is None:
        load_registries()
    return found


def _first_absent(module: str) -> str | None:
    """The outermost package of `module` (itself included) not imported yet, or None."""
    parts = module.split(".")
    for i in range(1, len(parts) + 1):
        name = ".".join(parts[:i])
        if name not in sys.modules:
            return name
    return None


class _Hide(MetaPathFinder):
    """A finder for which importing `name` (and so anything under it) fails, in the thread
    that installed it only."""

    def __init__(self, name: str):
        self.name, self.thread = name, threading.get_ident()

    def find_spec(self, fullname, path, target=None):
        if fullname == self.name and threading.get_ident() == self.thread:
            raise ImportError(f"{fullname} hidden while numba loads its registries "
                              "(rigc.kernels.numba_start)", name=fullname)
        return None


@contextmanager
def _hidden(name: str | None):
    """Within the block, `import name` fails in this thread (nothing if `name` is None)."""
    if name is None:
        yield
        return
    finder = _Hide(name)
    sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        sys.meta_path.remove(finder)
