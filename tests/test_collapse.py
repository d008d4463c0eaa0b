"""The candy-wrapper measure: forearm cross-section area under wrist roll, four rigs.

Measure: the area of each cross-section ring of the deformed forearm tube
divided by its rest area, minimum over the rings, at wrist rolls of 90°,
170° and 300°; plus the largest frame-to-frame vertex jump over an animated
0 -> 300° roll (1° per frame). Rigs (forearm along +X, length 24, radius 3):

* linear   — LBS, elbow + wrist, chain weights;
* dq       — the same, method dualQuaternion;
* three    — three twist joints at 1/4, 1/2, 3/4 of the forearm with
             multipliers 0.2, 0.5, 0.9, driven by the twist node;
* course   — the course's rig exactly as written: the same three joints,
             driven by a half-weighted X-only orient constraint (wrist and a
             rest copy) and the three expression lines; identical to `three`
             inside (-180°, 180°), it flips where the roll passes 180°;
* six      — six twist joints at k/6 of the forearm, falloff linear (1/6 steps).

Closed form for LBS: a ring weighted (1 - t, t) between two influences whose
rolls differ by Δ is scaled by |(1 - t) + t·e^{iΔ}|, so its area ratio is
(1 - t)^2 + t^2 + 2t(1 - t)·cos Δ, smallest at t = 1/2: cos²(Δ/2). Every
rig below has a ring at each segment's midpoint, so the minimum over the
rings is min over consecutive influences of cos²(Δ/2).
test_table checks every cell of the table documented in TABLE_DOC against these measures.
"""

import itertools
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, spec

LENGTH, RADIUS, SIDES = 24.0, 3.0, 24
ROLLS = (90.0, 170.0, 300.0)
FRAMES = 301  # wrist.rotateX 0 -> 300 at 1° per frame
TABLE_DOC = ROOT / "docs" / "guides" / "constraints.md"  # where the measured table lives
TABLE_ROWS = {  # the table's row labels -> the rigs below
    "plain linear (elbow + wrist)": "linear",
    "plain dual quaternion": "dq",
    "three twist joints 0.9/0.5/0.2, twist node": "three",
    "the course's rig (half-weighted X-only orient constraint + 3 expressions)": "course",
    "six twist joints, twist node": "six",
}


def _rig(joints: list[tuple[str, float]], chain: list[str], rings: int, extra: str = "",
         method: str = "linear") -> str:
    """Joint lines (name, x) under the elbow, a tube along `chain`, chain weights."""
    lines = "\n".join(f"  - {{name: {n}, parent: elbow, translate: [{x!r}, 0, 0]}}"
                      for n, x in joints)
    return f"""
frames: "1:{FRAMES}"
joints:
  - {{name: elbow}}
{lines}
meshes:
  - name: forearm
    tube: {{along: [{", ".join(chain)}], radius: {RADIUS}, ringsPerSegment: {rings}, sides: {SIDES}}}
deformers:
  - type: skinCluster
    mesh: forearm
    influences: [{", ".join(chain)}]
    weights: {{along: [{", ".join(chain)}]}}
    method: {method}
animation:
  wrist.rotateX: {{keys: [[1, 0], [{FRAMES}, {FRAMES - 1}]], tangents: linear}}
{extra}"""


def rigs() -> dict[str, tuple[str, list[float]]]:
    """name -> (spec body, rolls of the chain's influences as fractions of the wrist roll)."""
    wrist = [("wrist", LENGTH)]
    three = [("twist_3", LENGTH / 4), ("twist_2", LENGTH / 2), ("twist_1", 3 * LENGTH / 4)]
    six = [(f"twist_{7 - k}", k * LENGTH / 6) for k in range(1, 7)]  # twist_1 at the wrist
    return {
        "linear": (_rig(wrist, ["elbow", "wrist"], 12), [0, 1]),
        "dq": (_rig(wrist, ["elbow", "wrist"], 12, method="dualQuaternion"), [0, 1]),
        "three": (_rig(wrist + three, ["elbow", "twist_3", "twist_2", "twist_1", "wrist"], 4, """
twist:
  - {name: forearm_twist, driver: wrist, joints: [twist_1, twist_2, twist_3],
     multipliers: [0.9, 0.5, 0.2]}
"""), [0, 0.2, 0.5, 0.9, 1]),
        "course": (_rig(wrist + three + [("wrist_rest", LENGTH), ("wrist_half", LENGTH)],
                        ["elbow", "twist_3", "twist_2", "twist_1", "wrist"], 4, """
constraints:
  - {type: orient, driven: wrist_half, targets: [wrist, wrist_rest], axes: [x]}
expressions: |
  twist_1.rotateX = wrist_half.rotateX * 2 * .9;
  twist_2.rotateX = wrist_half.rotateX * 2 * .5;
  twist_3.rotateX = wrist_half.rotateX * 2 * .2;
"""), [0, 0.2, 0.5, 0.9, 1]),
        "six": (_rig(wrist + six, ["elbow"] + [n for n, _ in six], 2, f"""
twist:
  - {{name: forearm_twist, driver: wrist, joints: [{", ".join(f"twist_{i}" for i in range(1, 7))}],
     falloff: linear}}
"""), [k / 6 for k in range(7)]),
    }


def ring_areas(points: np.ndarray) -> np.ndarray:
    """(F, rings·sides, 3) tube points -> (F, rings) vector areas of the ring polygons."""
    rings = points.reshape(points.shape[0], -1, SIDES, 3)
    centred = rings - rings.mean(axis=2, keepdims=True)
    cross = np.cross(centred, np.roll(centred, -1, axis=2))
    return 0.5 * np.linalg.norm(cross.sum(axis=2), axis=-1)


def min_area_ratio(points: np.ndarray, rest: np.ndarray) -> np.ndarray:
    return (ring_areas(points) / ring_areas(rest[None])).min(axis=1)


def closed_form_lbs(fractions: list[float], roll: float) -> float:
    delta = np.radians(np.diff(np.array(fractions) * roll))
    return float(np.min(np.cos(delta / 2) ** 2))


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    out = {}
    for name, (body, fractions) in rigs().items():
        p = spec(tmp_path_factory.mktemp(name), body)
        frames = np.arange(1.0, FRAMES + 1)
        mesh = p.evaluate(frames).meshes["forearm"]
        at = {roll: float(min_area_ratio(mesh[[int(roll)]], mesh[0])[0]) for roll in ROLLS}
        jump = float(np.linalg.norm(np.diff(mesh, axis=0), axis=-1).max())
        out[name] = (at, jump, fractions)
    return out


def table_rows(doc: Path) -> tuple[list[str], dict[str, list[str]]]:
    """The candy-wrapper table in `doc`: its header cells and, per row label, its cells."""
    lines = doc.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| rig | @90°"))
    cells = [[c.strip() for c in line.strip().strip("|").split("|")]
             for line in itertools.takewhile(lambda ln: ln.startswith("|"), lines[start:])]
    header, rule, *rows = cells
    assert all(set(c) <= set("-:") for c in rule)
    return header, {row[0]: row[1:] for row in rows}


def rounds_to(value: float, printed: str) -> bool:
    """Whether `value` shows as `printed` at `printed`'s own number of decimals."""
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return f"{value:.{decimals}f}" == printed


def test_table(measured):
    """Every cell of the documented table is what this module measures, at its precision."""
    header, rows = table_rows(TABLE_DOC)
    assert header == ["rig"] + [f"@{r:g}°" for r in ROLLS] + ["max jump (cm)"]
    assert sorted(rows) == sorted(TABLE_ROWS), "the table's rigs changed: update TABLE_ROWS"
    for label, cells in rows.items():
        at, jump, _ = measured[TABLE_ROWS[label]]
        for roll, printed in zip(ROLLS, cells):
            assert rounds_to(at[roll], printed), (label, roll, at[roll], printed)
        number, _, note = cells[-1].partition(" ")
        assert rounds_to(jump, number), (label, jump, number)
        assert (note == "(flips at 180°)") == (jump > RADIUS), (label, jump, note)


@pytest.mark.parametrize("name", ["linear", "three", "six"])
def test_lbs_rigs_match_the_closed_form(measured, name):
    at, _, fractions = measured[name]
    for roll in ROLLS:
        assert at[roll] == pytest.approx(closed_form_lbs(fractions, roll), abs=1e-9)


def test_expected_levels(measured):
    assert measured["linear"][0][170.0] < 0.01
    assert measured["three"][0][170.0] > 0.6
    assert measured["six"][0][170.0] > 0.85
    assert all(v == pytest.approx(1.0, abs=1e-9) for v in measured["dq"][0].values())


def test_course_rig_equals_twist_node_inside_the_range_and_flips_past_it(measured):
    course, three = measured["course"], measured["three"]
    for roll in (90.0, 170.0):
        assert course[0][roll] == pytest.approx(three[0][roll], abs=1e-9)
    # past 180° the half-weighted constraint takes the short way: twist_1 jumps by ~324°
    assert course[1] > RADIUS
    assert three[1] <= RADIUS * np.radians(1.0) * (1 + 1e-9)


def test_smoothness(measured):
    """Twist-node rigs move at most r·1° per frame; DQ flips where the roll passes 180°."""
    step = RADIUS * np.radians(1.0)
    for name in ("linear", "three", "six"):
        assert measured[name][1] <= step * (1 + 1e-9)
    assert measured["dq"][1] > RADIUS  # a jump across the tube, not a smooth motion
