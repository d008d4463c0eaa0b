"""rigc render --hide (names or patterns) and --size W,H."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.image import imread

from helpers import ROOT
from rigc.cli import main

WALK = str(ROOT / "specs" / "walk_cycle.yaml")  # meshes leg_L (blue #9ab8d8), leg_R (orange)


def render(tmp_path, *options):
    out = tmp_path / "sheet.png"
    result = CliRunner().invoke(main, ["render", WALK, "--frames", "1,7", "-o", str(out),
                                       *options])
    return result, out


def colours(img):
    """Fractions of bluish (b > r) and orange (r > b) shaded pixels."""
    r, b = img[..., 0], img[..., 2]
    return float(np.mean(b - r > 0.08)), float(np.mean(r - b > 0.08))


def test_size_sets_the_picture_in_pixels(tmp_path):
    result, out = render(tmp_path, "--size", "640,360")
    assert result.exit_code == 0, result.output
    assert imread(out).shape[:2] == (360, 640)


def test_hidden_meshes_are_left_out_and_the_others_keep_their_colour(tmp_path):
    _, out = render(tmp_path, "--size", "800,400")
    blue, orange = colours(imread(out))
    assert blue > 0.01 and orange > 0.01
    for hide in ("leg_R", "*_R"):
        result, out = render(tmp_path, "--size", "800,400", "--hide", hide)
        assert result.exit_code == 0, result.output
        blue_only, orange_gone = colours(imread(out))
        assert blue_only > 0.01 and orange_gone == 0.0


@pytest.mark.parametrize("options, message", [
    (("--hide", "leg_X"), "--hide: error: --hide 'leg_X' matches no mesh (did you mean 'leg_R'?)"),
    (("--hide", "leg_L", "--hide", "leg_R"), "--hide hides every mesh: nothing is left"),
    (("--size", "640x360"), "--size '640x360' is not W,H in whole pixels"),
    (("--size", "20,20000"), "--size 20,20000: each side must be 64 to 8192 pixels"),
])
def test_bad_options_are_clear_errors_and_write_nothing(tmp_path, options, message):
    result, out = render(tmp_path, *options)
    assert result.exit_code == 2 and message in result.stderr, result.output
    assert not out.exists()
