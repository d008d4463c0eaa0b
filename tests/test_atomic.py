"""rigc.io.atomic: a failed write never damages the previous file or leaves litter."""

import os
import stat

import numpy as np
import pytest

from rigc.io.atomic import atomic_save_npz, atomic_write, atomic_write_bytes, atomic_write_text


def test_write_bytes_and_text_create_parents(tmp_path):
    target = tmp_path / "a" / "b" / "out.bin"
    atomic_write_bytes(target, b"\x00\x01abc")
    assert target.read_bytes() == b"\x00\x01abc"
    text_file = tmp_path / "c" / "out.txt"
    atomic_write_text(text_file, "h\u00e9llo\nworld\n")
    assert text_file.read_bytes() == "h\u00e9llo\nworld\n".encode("utf-8")


def test_text_mode_context(tmp_path):
    target = tmp_path / "t.txt"
    with atomic_write(target, "w") as f:
        f.write("line\n")
    assert target.read_text(encoding="utf-8") == "line\n"


def test_exception_keeps_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "mesh.obj"
    target.write_bytes(b"old contents")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_write(target) as f:
            f.write(b"new half-written contents")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"old contents"
    assert os.listdir(tmp_path) == ["mesh.obj"]


def test_exception_on_new_file_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(tmp_path / "new.bin") as f:
            f.write(b"x")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


def test_temp_file_is_hidden_in_same_folder(tmp_path):
    target = tmp_path / "x.npz"
    with atomic_write(target) as f:
        name = os.path.basename(f.name)
        assert os.path.dirname(f.name) == str(tmp_path)
        assert name.startswith(".x.npz.") and name.endswith(".tmp")
    assert os.listdir(tmp_path) == ["x.npz"]


def test_permissions_kept_or_default(tmp_path):
    old = tmp_path / "old.txt"
    old.write_text("a")
    os.chmod(old, 0o640)
    atomic_write_text(old, "b")
    assert stat.S_IMODE(old.stat().st_mode) == 0o640
    # A new file gets what a plain open() would give under the current umask.
    plain = tmp_path / "plain.txt"
    plain.write_text("a")
    new = tmp_path / "new.txt"
    atomic_write_text(new, "a")
    assert stat.S_IMODE(new.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_bad_mode_rejected(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        with atomic_write(tmp_path / "x", "ab"):
            pass
    assert os.listdir(tmp_path) == []


def test_npz_roundtrip_any_key_and_deterministic(tmp_path):
    arrays = {
        "weights": np.arange(12, dtype=np.float64).reshape(3, 4) / 7,
        "file": np.array([1, 2, 3], dtype=np.int32),  # would clash with np.savez(file, ...)
        "allow_pickle": np.zeros((0, 3)),
    }
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    atomic_save_npz(a, arrays)
    atomic_save_npz(b, arrays)
    assert a.read_bytes() == b.read_bytes()
    with np.load(a) as z:
        assert sorted(z.files) == sorted(arrays)
        for k, v in arrays.items():
            assert z[k].dtype == v.dtype and np.array_equal(z[k], v)


def test_npz_refuses_object_arrays_and_keeps_old(tmp_path):
    target = tmp_path / "cache.npz"
    atomic_save_npz(target, {"x": np.ones(2)})
    before = target.read_bytes()
    with pytest.raises(ValueError):
        atomic_save_npz(target, {"x": np.array([{"a": 1}], dtype=object)})
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["cache.npz"]
