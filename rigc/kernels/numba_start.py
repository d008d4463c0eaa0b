"""numba's start-up without its BLAS probe: the compiled kernels' first call, made cheap.

Why: numba's first dispatch in a process (compiling a kernel or loading it from the
on-disk cache) loads its CPU target's registries (numba.core.cpu.CPUContext.
load_additional_registries). One of them, numba.np.arraymath, probes at import time
whether BLAS is available (`_HAVE_BLAS = _check_blas()`) by importing
scipy.linalg.cython_blas, and importing scipy.linalg pulls in scipy._lib's array-API
layer, numpy.f2py and charset_normalizer: 0.2-0.3 s of a quiet 2-core machine, most of
what the compiled kernels cost a process beyond `import numba`. rigc's kernels use no
BLAS. The probe's answer only chooses how numba compiles np.correlate and np.convolve
(BLAS or its own loop); every BLAS-backed function (np.dot, @, np.linalg) checks for
scipy again when a kernel using it is compiled, and so still finds it.

How: load_numba loads the registries itself, as numba's first dispatch would, under
numba's compiler lock, while a meta-path finder makes `import scipy.linalg` (or `import
scipy`, whichever is not imported yet) fail in this thread only, so the probe answers
"no BLAS" at once. The finder is removed in `finally`. A process that has already
imported scipy.linalg, or whose numba registries are already loaded, is left exactly as
it is (the probe is then free or already answered). Other threads importing scipy
meanwhile are not affected: the finder answers only the loading thread.
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager
from importlib.abc import MetaPathFinder
from types import ModuleType

BLAS_PROBE = "scipy.linalg.cython_blas"  # what numba.np.arraymath imports to probe BLAS
REGISTRY_MARK = "numba.np.arraymath"  # imported once numba's CPU registries are loaded


def load_numba() -> ModuleType:
    """Import numba and load its CPU target's registries without the BLAS probe's scipy
    import (see the module docstring); returns the numba module. Cheap when done before."""
    # Threads that wait at a barrier sleep instead of spinning, unless the user chose: on a
    # shared machine spinning threads take the cores the other thread needs to reach the
    # barrier (bench_flesh, rigc.kernels.flesh_jit's 2 threads on a loaded 2-core machine:
    # 48-100 ms a frame spinning, 12-15 passive, 13-14 on one thread). Read when numba's
    # OpenMP pool starts, which every rigc kernel module reaches through here first.
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    import numba
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.registry import cpu_target

    with global_compiler_lock:  # no other thread compiles (or loads registries) meanwhile
        if REGISTRY_MARK not in sys.modules:
            with _hidden(_first_absent(BLAS_PROBE)):
                cpu_target.target_context.refresh()
    return numba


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
