"""The stateful-op machinery: pose at N == bake at N, chunks, disk cache, rest before start."""

from dataclasses import dataclass

import numpy as np
import pytest

from helpers import flip_middle_bit, forget_simulations, npy_with_header, spec
from rigc.evaluate import simulation
from rigc.evaluate.simulation import SimulationOp


@dataclass
class Integrator(SimulationOp):
    """acc_k = acc_{k-1} + x_k · dt: a closed form to test the machinery against."""

    OPCODE = "testIntegrator"

    def rest_state(self, inputs):
        return {"acc": np.zeros((len(next(iter(inputs.values()))),))}

    def initial(self, inputs):
        return {"acc": np.zeros(1)}

    def step(self, state, inputs, dt, fast=None):
        x = inputs[self.inputs[0]]
        acc = state["acc"][0] + np.cumsum(x) * dt
        if "started" not in state:  # the start frame itself stores 0
            acc = acc - x[0] * dt
        return {"acc": acc}, {"acc": acc[-1:], "started": np.ones(1)}

    def apply(self, inputs, stored):
        return {self.outputs[0]: stored["acc"]}


def program_with_integrator(tmp_path):
    p = spec(tmp_path, """
        fps: 10
        joints:
          - {name: a}
        animation:
          a.translateX: {keys: [[0, 0], [1000, 1000]], tangents: linear, infinity: linear}
        """)
    p.ops.append(Integrator(label="integrator", inputs=("a.translateX",), outputs=("acc",),
                            origin=("t", 1, 1), start_frame=5.0))
    return p


def closed_form(frame):
    """Σ_{k=6}^{frame} k · 0.1 (x = frame, dt = 1/10, nothing stored at the start frame 5)."""
    n = np.arange(6, int(frame) + 1)
    return float(n.sum() * 0.1)


@pytest.fixture(autouse=True)
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", str(tmp_path / "cache"))


def test_pose_equals_bake_equals_closed_form(tmp_path):
    p = program_with_integrator(tmp_path)
    single = p._run(p.ops, np.array([250.0]), {})["acc"]
    forget_simulations(p)
    batch = p._run(p.ops, np.arange(1.0, 260.0), {})["acc"]
    assert single[0] == pytest.approx(closed_form(250), rel=1e-6)
    assert batch[249] == pytest.approx(single[0], rel=1e-7)
    assert np.all(batch[:5] == 0)  # frames 1-5: before or at start


def test_fractional_frame_interpolates(tmp_path):
    p = program_with_integrator(tmp_path)
    out = p._run(p.ops, np.array([20.0, 20.5, 21.0]), {})["acc"]
    assert out[1] == pytest.approx((out[0] + out[2]) / 2, rel=1e-6)


def test_disk_cache_is_reused_and_keyed_by_overrides(tmp_path, monkeypatch):
    p = program_with_integrator(tmp_path)
    first = p._run(p.ops, np.array([150.0]), {})["acc"]
    forget_simulations(p)
    calls = []
    orig = Integrator.step
    monkeypatch.setattr(Integrator, "step", lambda *a: calls.append(1) or orig(*a))
    again = p._run(p.ops, np.array([150.0]), {})["acc"]
    assert calls == [] and again[0] == first[0]  # read from disk, not resimulated
    other = p._run(p.ops, np.array([150.0]), {"a.translateX": 2.0})["acc"]
    assert calls and other[0] == pytest.approx(2.0 * 0.1 * (150 - 5), rel=1e-6)
    assert len(list((tmp_path / "cache" / "sim").iterdir())) == 2


def test_cache_can_be_disabled(tmp_path, monkeypatch):
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    assert simulation._cache_root() is None
    p = program_with_integrator(tmp_path)
    assert p._run(p.ops, np.array([30.0]), {})["acc"][0] == pytest.approx(closed_form(30), rel=1e-6)


def test_memory_cache_is_bounded_and_lives_with_the_program(tmp_path, monkeypatch):
    """Each override set is one cache in the op's runtime state; past MEMORY_CACHES the
    least recently used goes (a long session of --set tweaks does not grow without end),
    and a second program from the same spec starts with none of the first's."""
    monkeypatch.setenv("RIGC_CACHE_DIR", "")
    p = program_with_integrator(tmp_path)
    op = next(o for o in p.ops if isinstance(o, SimulationOp))
    values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    for v in values:
        got = p._run(p.ops, np.array([40.0]), {"a.translateX": v})["acc"][0]
        assert got == pytest.approx(v * 0.1 * (40 - 5), rel=1e-9)  # Σ_{k=6}^{40} v · 0.1
    kept = op.state().caches
    assert len(kept) == simulation.MEMORY_CACHES
    assert [c.overrides["a.translateX"] for c in kept.values()] == values[-simulation.MEMORY_CACHES:]
    p._run(p.ops, np.array([40.0]), {"a.translateX": values[-4]})  # used again: now the newest
    assert next(reversed(kept.values())).overrides["a.translateX"] == values[-4]
    other = program_with_integrator(tmp_path)
    assert all(o.runtime is None for o in other.ops if isinstance(o, SimulationOp))


@dataclass
class InPlaceIntegrator(Integrator):
    """The Integrator, but stepping its state in place (the caller's arrays become the new
    state): the checkpoint written meanwhile must still hold each chunk's own end state."""

    OPCODE = "testInPlaceIntegrator"

    def step(self, state, inputs, dt, fast=None):
        stored, new = super().step(state, inputs, dt, fast)
        state["acc"][...] = new["acc"]
        state["started"] = new["started"]
        return stored, state


def test_checkpoints_written_in_the_background_are_each_chunks_own(tmp_path):
    p = program_with_integrator(tmp_path)
    p.ops[-1] = InPlaceIntegrator(label="integrator", inputs=("a.translateX",),
                                  outputs=("acc",), origin=("t", 1, 1), start_frame=5.0)
    p._run(p.ops, np.array([350.0]), {})
    chunk = simulation.CHUNK_FRAMES
    (folder,) = (tmp_path / "cache" / "sim").iterdir()
    states = sorted(folder.glob("state*.npz"))
    assert len(states) == len(sorted(folder.glob("chunk*.npz"))) == 4  # all on disk on return
    for k, path in enumerate(states):
        with np.load(path) as npz:  # frame 5 + 100 k + 99 ends chunk k
            assert npz["acc"][0] == pytest.approx(closed_form(5 + chunk * k + chunk - 1),
                                                  rel=1e-9)


@pytest.mark.parametrize("damage", ["flipped_byte", "unparseable_header", "not_a_zip"])
def test_a_damaged_checkpoint_is_simulated_again(tmp_path, damage):
    """A checkpoint on disk that cannot be read whole (bit rot, a foreign file) is not an
    error: the simulation runs again from the last good one and gives the closed form."""
    import zipfile

    p = program_with_integrator(tmp_path)
    p._run(p.ops, np.array([150.0]), {})
    forget_simulations(p)
    (folder,) = (tmp_path / "cache" / "sim").iterdir()
    checkpoint = sorted(folder.glob("chunk*.npz"))[0]
    if damage == "flipped_byte":
        flip_middle_bit(checkpoint)
    elif damage == "unparseable_header":  # unclosed: numpy's parser raises SyntaxError
        with zipfile.ZipFile(checkpoint, "w") as z:
            z.writestr("acc.npy", npy_with_header(
                b"{'descr': '<f8', 'fortran_order': False, 'shape': (1,", bytes(8)))
    else:
        checkpoint.write_bytes(b"not a zip at all")
    again = p._run(p.ops, np.array([150.0]), {})["acc"]
    assert again[0] == pytest.approx(closed_form(150), rel=1e-6)
