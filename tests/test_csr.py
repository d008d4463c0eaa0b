"""rigc.kernels.csr: scipy's own sparse product without importing scipy.sparse, checked bit
for bit against scipy.sparse.csr_matrix (the independent construction and product), its
fallback, and that loading it leaves scipy.sparse unimported."""

import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse

from rigc.kernels import csr
from rigc.kernels.csr import Csr


def tables(rows: int, per_row: int, columns: int, seed: int):
    """(rows, per_row) columns with repeats (summed) and values, explicit zeros among them."""
    rng = np.random.default_rng(seed)
    cols = rng.integers(0, columns, (rows, per_row))
    if per_row > 1:
        cols[::3, 1] = cols[::3, 0]  # repeated columns
        cols[::7, 2:4] = cols[::7, :1]
    vals = rng.normal(size=(rows, per_row))
    vals[::5, -1] = 0.0  # explicit zeros stay entries, as in scipy
    return cols, vals


def scipy_matrix(cols, vals, columns):
    rows = np.repeat(np.arange(len(cols)), cols.shape[1])
    return scipy.sparse.csr_matrix((vals.ravel(), (rows, cols.ravel())),
                                   shape=(len(cols), columns))


@pytest.mark.parametrize("rows, per_row, columns, vectors", [(1, 1, 1, 1), (300, 8, 40, 7),
                                                              (2049, 16, 400, 96), (5, 4, 3, 0)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_product_is_scipys_bit_for_bit(rows, per_row, columns, vectors, dtype):
    cols, vals = tables(rows, per_row, columns, seed=rows)
    ours = Csr.from_rows(cols, vals, columns).astype(dtype)
    theirs = scipy_matrix(cols, vals, columns).astype(dtype)
    np.testing.assert_array_equal(ours.indptr, theirs.indptr)
    np.testing.assert_array_equal(ours.indices, theirs.indices)
    np.testing.assert_array_equal(ours.data, theirs.data)
    dense = np.random.default_rng(1).normal(size=(columns, vectors)).astype(dtype)
    product = ours @ dense
    assert product.dtype == dtype and product.shape == (rows, vectors)
    np.testing.assert_array_equal(product, theirs @ dense)
    for a, b in ((0, rows), (rows // 3, rows // 2 + 1), (rows - 1, rows)):
        np.testing.assert_array_equal(ours[a:b] @ dense, theirs[a:b] @ dense)


def test_the_product_is_the_written_out_sum():
    cols = np.array([[2, 0, 2], [1, 1, 1]])
    vals = np.array([[1.0, 2.0, 3.0], [0.5, 0.25, 0.25]])
    matrix = Csr.from_rows(cols, vals, 3)
    np.testing.assert_array_equal(matrix.indptr, [0, 2, 3])
    np.testing.assert_array_equal(matrix.indices, [0, 2, 1])
    np.testing.assert_array_equal(matrix.data, [2.0, 4.0, 1.0])
    dense = np.array([[1.0, 10.0], [100.0, 1000.0], [3.0, 30.0]])
    np.testing.assert_array_equal(matrix @ dense, [[2.0 + 12.0, 20.0 + 120.0], [100.0, 1000.0]])
    np.testing.assert_array_equal(matrix @ dense[:, ::-1],  # a strided operand is copied
                                  [[20.0 + 120.0, 2.0 + 12.0], [1000.0, 100.0]])


def test_mismatched_operands_are_refused():
    matrix = Csr.from_rows(np.array([[0, 1]]), np.array([[1.0, 2.0]]), 2)
    with pytest.raises(ValueError, match="do not match"):
        matrix @ np.ones((3, 2))
    with pytest.raises(ValueError, match="do not match"):
        matrix @ np.ones((2, 2), np.float32)


def test_where_the_extension_cannot_be_loaded_alone_scipy_sparse_gives_the_same(monkeypatch):
    cols, vals = tables(200, 8, 30, seed=3)
    dense = np.random.default_rng(2).normal(size=(30, 5))
    direct = Csr.from_rows(cols, vals, 30) @ dense
    monkeypatch.setattr(csr, "_load_extension", lambda: None)
    monkeypatch.delitem(sys.modules, csr.EXTENSION)
    csr.matvecs.cache_clear()
    try:
        through_scipy = Csr.from_rows(cols, vals, 30) @ dense
    finally:
        csr.matvecs.cache_clear()
    np.testing.assert_array_equal(through_scipy, direct)
    np.testing.assert_array_equal(through_scipy, scipy_matrix(cols, vals, 30) @ dense)


def test_loading_it_does_not_import_scipy_sparse_which_then_shares_it():
    code = ("import sys, numpy as np; from rigc.kernels.csr import Csr, EXTENSION;"
            "m = Csr.from_rows(np.array([[0, 1]]), np.array([[1.0, 2.0]]), 2);"
            "assert (m @ np.ones((2, 1)) == 3.0).all();"
            "alone = 'scipy.sparse' not in sys.modules; loaded = sys.modules[EXTENSION];"
            "import scipy.sparse, scipy.sparse._sparsetools as t;"
            "print(alone, t is loaded, (scipy.sparse.csr_matrix(np.eye(2)) @ np.ones(2)).sum())")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.split() == ["True", "True", "2.0"]
