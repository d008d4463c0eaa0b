"""Numeric bounds shared by every layer (the spec's frame ranges, the CLI's --frame,
Program.evaluate), kept here so that no layer imports upward to find them."""

MAX_FRAMES = 1_000_000  # frames in one range, a frame's magnitude, a simulation's length
