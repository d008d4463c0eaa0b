"""Numeric bounds shared by every layer (the spec's frame ranges, the CLI's --frame,
Program.evaluate, the spec's and --set's numbers), kept here so that no layer imports upward to find them."""

MAX_FRAMES = 1_000_000  # frames in one range, a frame's magnitude, a simulation's length
MAX_NUMBER = 1e12  # no rig needs more (1e12 cm is 1e7 km); far below where products overflow
