"""USD round trip: every shipped spec exported to USD (deformers that are not linear skinning
baked into blend shapes) and imported back bakes as the original does at every exported
frame, to 1e-5 × the mesh's size, plus, where joints scale, what SkelAnimation's half-float
scales cost (HALF_SCALE_TOLERANCE; the export's lossy report names that loss). The
import also equals UsdSkel's own skinning of the exported file to 1e-5 × size (both
read the same half floats)."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import ROOT
from rigc.api import load
from rigc.io.rigview import rig_export
from tools import require_module

pxr = require_module("pxr", "read USD files (usd-core, the interchange extra)")

from rigc.io.usd_export import export_usd  # noqa: E402
from rigc.io.usd_import import import_usd  # noqa: E402
from test_usd import usdskel_points  # noqa: E402

SLOW = {"creature", "beast_sliding"}  # 8-15 s each: run with -m slow
SPECS = [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
         for p in sorted((ROOT / "specs").glob("*.yaml"))]
RELATIVE = 1e-5  # of the mesh's size (its rest bounding-box diagonal)
HALF_RELATIVE = 2.0 ** -11  # a half float's rounding, relative, per scale channel


def half_scale_tolerance(rig, size: float) -> float:
    """HALF_SCALE_TOLERANCE: a joint scale s is stored as a half float, off by up to
    2^-11 · |s|; a point at distance `size` under it moves by up to that times size."""
    scales = np.concatenate([s for _, _, s in rig.local_trs().values()])
    if np.all(np.abs(scales - 1.0) < 1e-9):
        return 0.0
    return HALF_RELATIVE * float(np.abs(scales).max()) * size


HALF_SCALE_TOLERANCE = half_scale_tolerance


@pytest.mark.parametrize("spec_path", SPECS)
def test_usd_export_then_import_bakes_as_the_original(spec_path, tmp_path):
    program = load(spec_path)
    a, b = program.frame_range
    frames = np.arange(a, b + 1.0)
    rig = rig_export(program, frames, bake_deformers=True)
    out = tmp_path / f"{spec_path.stem}.usdc"
    export_usd(rig, out)
    report = import_usd(out, tmp_path / f"{spec_path.stem}.yaml")
    back = load(report.spec).evaluate(frames).meshes
    original = program.evaluate(frames).meshes
    skinned = {m.name for m in rig.meshes if m.skin is not None}
    assert set(back) == skinned
    unskinned = set(original) - skinned  # written as time-sampled points: noted, not imported
    assert all(any(f"/{n} not imported" in note for note in report.notes) for n in unskinned)
    usdskel = usdskel_points(out, frames)  # the oracle: UsdSkel's own skinning of the file
    for name in skinned:
        size = float(np.linalg.norm(np.ptp(original[name][0], axis=0)))
        tol = RELATIVE * size + HALF_SCALE_TOLERANCE(rig, size)
        assert np.abs(back[name] - original[name]).max() <= tol, name
        assert np.abs(back[name] - usdskel[name]).max() <= RELATIVE * size, name
    if HALF_SCALE_TOLERANCE(rig, 1.0):
        assert any("half floats" in line for line in rig.lossy)
