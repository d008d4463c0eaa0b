"""The in-place npz writer, read back by numpy and checked by zipfile's own CRCs."""

import zipfile
import zlib

import numpy as np
import pytest

from rigc.io.npz_stream import Member, NpzStream


def _arrays(seed=0):
    rng = np.random.default_rng(seed)
    return {"body": rng.normal(size=(12, 50, 3)).astype("<f4"),
            "eyes": rng.normal(size=(12, 4, 3)).astype("<f4"), "frames": np.arange(1.0, 13.0)}


def _members(arrays):
    return [Member(k, v.dtype.str, v.shape) for k, v in arrays.items()]


def _write(path, arrays, chunk=5, state=None, start=0):
    with NpzStream(path, _members(arrays), state) as stream:
        if state is None:
            stream.write("frames", arrays["frames"])
        for a in range(start, 12, chunk):
            stream.write("body", arrays["body"][a:a + chunk])
            stream.write("eyes", arrays["eyes"][a:a + chunk])
        stream.finish()


def test_numpy_reads_it_and_zipfile_checks_every_crc(tmp_path):
    arrays, path = _arrays(), tmp_path / "a.npz"
    _write(path, arrays)
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None
        assert [i.filename for i in zf.infolist()] == ["body.npy", "eyes.npy", "frames.npy"]
        body = zf.read("body.npy")
        assert zf.getinfo("body.npy").CRC == zlib.crc32(body)  # zlib's own checksum
    with np.load(path) as npz:
        for name, value in arrays.items():
            np.testing.assert_array_equal(npz[name], value)
            assert npz[name].dtype == value.dtype


def test_chunking_is_invisible_and_a_resumed_writer_gives_the_same_bytes(tmp_path):
    arrays = _arrays(1)
    _write(tmp_path / "one.npz", arrays, chunk=12)
    _write(tmp_path / "five.npz", arrays, chunk=5)
    with NpzStream(tmp_path / "cut.npz", _members(arrays)) as stream:
        stream.write("frames", arrays["frames"])
        stream.write("body", arrays["body"][:6])
        stream.write("eyes", arrays["eyes"][:6])
        state = stream.state()
    with NpzStream(tmp_path / "cut.npz", _members(arrays), state) as probe:
        assert probe.verify()
    _write(tmp_path / "cut.npz", arrays, chunk=3, state=state, start=6)
    one = (tmp_path / "one.npz").read_bytes()
    assert (tmp_path / "five.npz").read_bytes() == one == (tmp_path / "cut.npz").read_bytes()


def test_verify_finds_a_changed_byte(tmp_path):
    arrays, path = _arrays(2), tmp_path / "v.npz"
    with NpzStream(path, _members(arrays)) as stream:
        stream.write("body", arrays["body"][:4])
        state = stream.state()
    data = bytearray(path.read_bytes())
    data[-7] ^= 0x01
    path.write_bytes(bytes(data))
    with NpzStream(path, _members(arrays), state) as probe:
        assert not probe.verify()


def test_too_much_or_too_little_data_is_refused(tmp_path):
    arrays = _arrays(3)
    with NpzStream(tmp_path / "x.npz", _members(arrays)) as stream:
        with pytest.raises(ValueError, match="more data"):
            stream.write("frames", np.arange(13.0))
        stream.write("frames", arrays["frames"])
        with pytest.raises(ValueError, match="not complete"):
            stream.finish()
