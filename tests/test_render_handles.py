"""rigc render --handles: IK handles and poles drawn where an orthographic camera puts them.

The expected pixels are a closed form: the front camera looks down -Z with screen x = X
and y = Y; the panel's limits are the meshes' bounds padded by 5 % of the larger side
(the mesh is a grid of known extent); a single panel is matplotlib's default subplot
box (left 0.125, right 0.9, bottom 0.11, top 0.88 of the figure), shrunk to equal
aspect about its centre.
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.image import imread

from helpers import rigc_in_process
from rigc.io.render import HANDLE_COLOUR, POLE_COLOUR, POLE_LINE

W, H = 800, 600
HANDLE = (14.0, 6.0, 0.0)
POLE = (6.0, 14.0, 0.0)
SPEC = f"""\
rigc: 1
name: handles
joints:
  - {{name: a}}
  - {{name: b, parent: a, translate: [10, 0, 0]}}
  - {{name: c, parent: b, translate: [10, 0, 0]}}
ik:
  - {{type: rotatePlane, name: arm_ik, startJoint: a, endJoint: c,
     translate: {list(HANDLE)}, poleVector: {list(POLE)}}}
meshes:
  - {{name: card, grid: {{size: [40, 30], divisions: [2, 2], plane: xy, center: [10, 5, -1]}}}}
"""  # the card is not skinned: the IK turns joint a


def pixel(x: float, y: float) -> tuple[float, float]:
    """(column, row) of the world point (x, y, z) in the front view, rows from the top."""
    xlim, ylim = (-10 - 2, 30 + 2), (-10 - 2, 20 + 2)  # grid bounds, pad 0.05 * 40
    box_w, box_h = (0.9 - 0.125) * W, (0.88 - 0.11) * H
    dx, dy = xlim[1] - xlim[0], ylim[1] - ylim[0]
    s = min(box_w / dx, box_h / dy)  # pixels per unit, equal aspect
    left = 0.125 * W + (box_w - s * dx) / 2
    bottom = 0.11 * H + (box_h - s * dy) / 2
    return left + (x - xlim[0]) * s, H - (bottom + (y - ylim[0]) * s)


def centroid(img: np.ndarray, colour: str) -> tuple[float, float]:
    near = np.linalg.norm(img[..., :3] - to_rgb(colour), axis=-1) < 0.1
    rows, cols = np.nonzero(near)
    assert len(rows) > 10, colour
    return cols.mean() + 0.5, rows.mean() + 0.5  # pixel centres


@pytest.fixture(scope="module")
def picture(tmp_path_factory):
    folder = tmp_path_factory.mktemp("render")
    (folder / "h.yaml").write_text(SPEC)
    code, err = rigc_in_process("render", "h.yaml", "--frames", "1", "--camera", "front",
                                "--size", f"{W},{H}", "--handles", "-o", "h.png", cwd=folder)
    assert code == 0, err
    return imread(folder / "h.png")


def test_the_handle_and_the_pole_are_at_their_projected_pixels(picture):
    assert picture.shape[:2] == (H, W)
    for colour, (x, y, _) in ((HANDLE_COLOUR, HANDLE), (POLE_COLOUR, POLE)):
        got = centroid(picture, colour)
        np.testing.assert_allclose(got, pixel(x, y), atol=1.5, err_msg=colour)


def test_the_pole_line_runs_to_the_chain_mid_joint(picture):
    """The IK puts c on the handle; b is where the two 10-unit bones meet, on the pole's
    side of a -> handle (closed form: the isosceles triangle a, b, handle)."""
    a, handle, pole = np.zeros(2), np.array(HANDLE[:2]), np.array(POLE[:2])
    d = np.linalg.norm(handle)
    along = handle / d
    side = np.array([-along[1], along[0]])
    if side @ pole < 0:
        side = -side
    b = a + along * d / 2 + side * np.sqrt(100 - (d / 2) ** 2)
    line = np.linalg.norm(picture[..., :3] - to_rgb(POLE_LINE), axis=-1) < 0.25
    for t in (0.3, 0.5, 0.7):  # points along the segment, clear of the diamond
        col, row = pixel(*(pole + t * (b - pole)))
        r, c = int(row), int(col)
        assert line[r - 2:r + 3, c - 2:c + 3].any(), t
    # and nothing of that colour far off the segment, e.g. towards the chain's end
    col, row = pixel(*(pole + 0.5 * (handle - pole)))
    assert not line[int(row) - 2:int(row) + 3, int(col) - 2:int(col) + 3].any()


def test_without_the_option_no_handle_is_drawn(tmp_path):
    (tmp_path / "h.yaml").write_text(SPEC)
    code, err = rigc_in_process("render", "h.yaml", "--frames", "1", "--camera", "front",
                                "--size", f"{W},{H}", "-o", "h.png", cwd=tmp_path)
    assert code == 0, err
    img = imread(tmp_path / "h.png")
    for colour in (HANDLE_COLOUR, POLE_COLOUR):
        assert not (np.linalg.norm(img[..., :3] - to_rgb(colour), axis=-1) < 0.1).any()
