# The elbow correctives: ONE component, instanced on the left and mirrored
# (creature.yaml lists its instance before the arms', so each corrective sits
# before its arm's skin cluster). A bicep bulge sculpted on arm_skin_L with the
# elbow bent 90° (creature_elbow_sculpt_L.ply, what `rigc pose creature.yaml
# --at-pose elbow_corrective_L.bicep_bulge` writes, plus the bulge), turned on
# by the elbow's bend (0 -> -90°). The right side reads the same sculpt through
# the vertex symmetry map of the two arm skins (`mirror:` on its copy). A .ply
# keeps float64 coordinates: an .obj's 9 digits would move every vertex by
# ~5e-7, and the corrective would store those as deltas on the whole arm.
# tests/test_creature.py regenerates the sculpt.
components:
  elbow_corrective:
    body:
      deformers:
        - type: corrective
          name: "elbow_corrective${suffix}"
          mesh: "arm_skin${suffix}"
          targets:
            - name: bicep_bulge
              pose: {"elbow${suffix}.rotateY": -90}
              sculpt: "creature_elbow_sculpt${suffix}.ply"
      drivenKeys:
        - driven: "elbow_corrective${suffix}.bicep_bulge"
          curves: [{driver: "elbow${suffix}.rotateY", keys: [[0, 0], [-90, 1]], tangents: linear}]
