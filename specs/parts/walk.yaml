# The creature's walk cycle: 25 keyed frames, frame 25 repeating frame 1 (a
# 24-frame period, cycle infinity). The pelvis and both foot IK handles travel
# 112 cm per cycle with cycle-with-offset, so the creature keeps walking; the
# right side runs half a cycle (12 frames) behind the left. Handles are world
# positions, so the right side's are written by hand (x would be negated; only
# y and z are keyed). Rotations on mirrored joints take the same values for
# the mirrored pose. Kept in its own file so a test can swap it out for the
# rest pose.
animation:
  # body: down after each contact (4, 16), up at passing (7, 19), forward
  pelvis.translateY:
    keys: [[1, 88], [4, 86.5], [7, 90], [10, 88.5], [13, 88], [16, 86.5], [19, 90], [22, 88.5], [25, 88]]
    infinity: cycle
  pelvis.translateZ: {keys: [[1, 0], [25, 112]], tangents: linear, infinity: cycleOffset}
  pelvis.rotateY: {keys: [[1, 6], [13, -6], [25, 6]], infinity: cycle}
  # the spine curve's top control sways and leans (the spline-IK spine follows)
  spine_cv_3.translateX: {keys: [[1, -2], [13, 2], [25, -2]], infinity: cycle}
  spine_cv_3.translateZ: {keys: [[1, 3], [7, 4.5], [13, 3], [19, 4.5], [25, 3]], infinity: cycle}
  spine_cv_2.translateZ: {keys: [[1, 1], [7, 2], [13, 1], [19, 2], [25, 1]], infinity: cycle}
  # feet (IK): left plants at frame 1, swings 13 -> 25; right swings 1 -> 13
  leg_ik_L.translateY: {keys: [[1, 8], [13, 8], [19, 20], [25, 8]], infinity: cycle}
  leg_ik_L.translateZ: {keys: [[1, 28], [13, 28], [25, 140]], infinity: cycleOffset}
  leg_ik_R.translateY: {keys: [[1, 8], [7, 20], [13, 8], [25, 8]], infinity: cycle}
  leg_ik_R.translateZ: {keys: [[1, -28], [13, 84], [25, 84]], infinity: cycleOffset}
  # FK keys (what ikBlend 0 shows): hips swing about their local Y
  hip_L.rotateZ: {keys: [[1, 20], [13, -20], [25, 20]], infinity: cycle}
  hip_R.rotateZ: {keys: [[1, -20], [13, 20], [25, -20]], infinity: cycle}
  knee_L.rotateZ: {keys: [[1, 5], [13, 10], [19, 60], [25, 5]], infinity: cycle}
  knee_R.rotateZ: {keys: [[1, 10], [7, 60], [13, 5], [25, 10]], infinity: cycle}
  # arms hang (down about Z) and swing against the legs; elbows bend, wrists roll
  arm_L.rotateZ: {keys: [[1, -65], [25, -65]], infinity: cycle}
  arm_R.rotateZ: {keys: [[1, -65], [25, -65]], infinity: cycle}
  arm_L.rotateY: {keys: [[1, 20], [13, -20], [25, 20]], infinity: cycle}
  arm_R.rotateY: {keys: [[1, -20], [13, 20], [25, -20]], infinity: cycle}
  arm_L.rotateX: {keys: [[1, -15], [13, 15], [25, -15]], infinity: cycle}
  arm_R.rotateX: {keys: [[1, 15], [13, -15], [25, 15]], infinity: cycle}
  elbow_L.rotateY: {keys: [[1, -15], [13, -50], [25, -15]], infinity: cycle}
  elbow_R.rotateY: {keys: [[1, -50], [13, -15], [25, -50]], infinity: cycle}
  wrist_L.rotateX: {keys: [[1, -40], [13, 60], [25, -40]], infinity: cycle}
  wrist_R.rotateX: {keys: [[1, 60], [13, -40], [25, 60]], infinity: cycle}
  # the human-to-beast blend: human for the first cycle, beast by frame 49
  beast.blend: {keys: [[1, 0], [25, 0], [49, 1]], tangents: auto}
