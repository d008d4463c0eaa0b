"""Compressed sparse rows and their product with a dense matrix: scipy's own C++ loop,
without importing scipy.sparse.

Why: the numpy path's skinning is a sparse product (rigc.kernels.skin, skin_csr32), and
scipy's (`scipy.sparse._sparsetools.csr_matvecs`, one multiply-add per entry and column,
the GIL released) is the right kernel for it. Loading that extension module takes 0.2 ms,
but `import scipy.sparse` takes 0.1-0.2 s (2 cores, AMD EPYC, scipy 1.17): scipy._lib's
array-API layer clones numpy's namespace, which imports numpy.f2py, numpy.testing and
numpy.ma. That was more than a pose's whole evaluation, so short calls had a numpy gather
kernel of their own, ≈ 10x slower per vertex-frame, and a bake's cost per frame changed
with its length (the scipy import appeared at ≈ 100 frames).

So `matvecs()` loads the extension module by itself, from scipy's installed package
(registered under its own name, `scipy.sparse._sparsetools`, so that a later `import
scipy.sparse` finds it loaded). Where that is not possible (scipy laid out otherwise), it
imports scipy.sparse and takes the same function from there. `Csr @ dense` is then
exactly what scipy's `csr_matrix @ dense` runs (scipy.sparse._compressed
`_matmul_multivector`), bit for bit (tests/test_csr.py compares them on random matrices,
repeated columns included).

Layout: `Csr.from_rows` takes the entries as (R, P) tables (at most P per row) and stores
them as scipy's canonical CSR: per row sorted by column, a run of equal columns summed in
order into one entry, explicit zeros kept (as scipy keeps the zero weights it is given).
"""

from __future__ import annotations

import sys
from functools import cache

import numpy as np

EXTENSION = "scipy.sparse._sparsetools"


@cache
def matvecs():
    """scipy's `csr_matvecs(n_row, n_col, n_vecs, indptr, indices, data, x, y)` (y += A·x,
    x (n_col, n_vecs) and y (n_row, n_vecs) raveled): from the extension module alone where
    it can be loaded so, else through `import scipy.sparse`."""
    module = sys.modules.get(EXTENSION) or _load_extension()
    if module is None:
        from scipy.sparse import _sparsetools as module  # the same function, 0.1-0.2 s later
    return module.csr_matvecs


def _load_extension():
    """scipy.sparse._sparsetools loaded from its file without its package's __init__, or None
    where scipy is missing or laid out otherwise."""
    import importlib.machinery
    import importlib.util

    try:
        spec = importlib.util.find_spec("scipy")
    except (ImportError, ValueError):
        return None
    folders = list(spec.submodule_search_locations or ()) if spec is not None else []
    for folder in folders:
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = f"{folder}/sparse/_sparsetools{suffix}"
            try:
                loader = importlib.machinery.ExtensionFileLoader(EXTENSION, path)
                found = importlib.util.spec_from_file_location(EXTENSION, path, loader=loader)
                module = importlib.util.module_from_spec(found)
                loader.exec_module(module)
            except (ImportError, OSError):
                continue
            if hasattr(module, "csr_matvecs"):
                return sys.modules.setdefault(EXTENSION, module)
    return None


def _canonical_rows(cols: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, P) column and value tables -> the same tables per row sorted by column, each run
    of equal columns summed in order into its first entry, the others' values set to 0.0
    (rows keep P entries; `Csr.from_rows` drops the summed-away ones)."""
    order = np.argsort(cols, axis=1, kind="stable")
    cols = np.take_along_axis(cols, order, axis=1)
    vals = np.take_along_axis(vals, order, axis=1).copy()
    start = np.zeros(len(cols), dtype=np.int64)  # where the current run of equal columns began
    for p in range(1, cols.shape[1]):
        same = cols[:, p] == cols[:, p - 1]
        start = np.where(same, start, p)
        rows = np.flatnonzero(same)
        vals[rows, start[rows]] += vals[rows, p]
        vals[rows, p] = 0.0
    return cols, vals


class Csr:
    """A (rows × columns) sparse matrix in scipy's canonical CSR arrays: `indptr` (R + 1,),
    `indices` and `data` (entries,), int32 indices. `csr @ dense` (columns, n) -> (rows, n)
    of `data`'s dtype; `csr[a:b]` the rows a..b-1; `astype(dtype)`."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray,
                 shape: tuple[int, int]):
        self.indptr, self.indices, self.data = indptr, indices, data
        self.shape = (int(shape[0]), int(shape[1]))
        self._matvecs = matvecs()  # resolved here, on the constructing thread

    @classmethod
    def from_rows(cls, cols: np.ndarray, vals: np.ndarray, columns: int) -> Csr:
        """From (R, P) tables of column indices and values (P entries per row, any order,
        columns may repeat: summed)."""
        cols, vals = _canonical_rows(np.asarray(cols, np.int64), np.asarray(vals, np.float64))
        keep = np.ones(cols.shape, dtype=bool)
        keep[:, 1:] = cols[:, 1:] != cols[:, :-1]  # the first entry of each run of columns
        indptr = np.zeros(len(cols) + 1, dtype=np.int32)
        np.cumsum(keep.sum(axis=1), out=indptr[1:])
        return cls(indptr, cols[keep].astype(np.int32), vals[keep], (len(cols), columns))

    def astype(self, dtype) -> Csr:
        return Csr(self.indptr, self.indices, self.data.astype(dtype), self.shape)

    def __getitem__(self, rows: slice) -> Csr:
        start, stop, step = rows.indices(self.shape[0])
        if step != 1:
            raise ValueError("only row ranges of step 1")
        stop = max(start, stop)
        a, b = int(self.indptr[start]), int(self.indptr[stop])
        return Csr(self.indptr[start:stop + 1] - a, self.indices[a:b], self.data[a:b],
                   (stop - start, self.shape[1]))

    def __matmul__(self, dense: np.ndarray) -> np.ndarray:
        out = np.zeros((self.shape[0], np.shape(dense)[-1]), dtype=self.data.dtype)
        return self.accumulate(dense, out)

    def accumulate(self, dense: np.ndarray, out: np.ndarray) -> np.ndarray:
        """out += self @ dense, in place: each output's sum continues from its value in `out`,
        adding a row's entries in order (out: (rows, n) C-contiguous, of data's dtype)."""
        if dense.ndim != 2 or dense.shape[0] != self.shape[1] or dense.dtype != self.data.dtype:
            raise ValueError(f"({self.shape[0]} x {self.shape[1]}) {self.data.dtype} CSR times "
                             f"{dense.shape} {dense.dtype}: shapes or dtypes do not match")
        if out.shape != (self.shape[0], dense.shape[1]) or out.dtype != self.data.dtype \
                or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous ({self.shape[0]}, {dense.shape[1]}) "
                             f"{self.data.dtype}")
        dense = np.ascontiguousarray(dense)
        self._matvecs(self.shape[0], self.shape[1], dense.shape[1], self.indptr, self.indices,
                      self.data, dense.ravel(), out.ravel())
        return out
