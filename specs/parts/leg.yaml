# The creature's leg, written once for the left side (+X) and mirrored:
# scenario 8's hip -> knee -> ankle -> ball (X along the bones, the knee
# bending about Z; specs/leg_ikfk.yaml's numbers) with a rotate-plane IK
# handle (unparented: its translate is the ankle's world target, default the
# ankle's rest position) whose pole vector is constrained to a locator in
# front of the knee, riding with the pelvis. ikBlend 1 is IK, 0 the joints'
# own (FK) keys. `${parent}` is the world-aligned pelvis joint.
components:
  leg:
    params:
      hipHeight: {type: float, default: -3}
      ikBlend: {type: float, default: 1, min: 0, max: 1}
    body:
      joints:
        - {name: "hip${suffix}", translate: [10, "${hipHeight}", 0], jointOrient: [-90, -3.814075, -90]}
        - {name: "knee${suffix}", parent: "hip${suffix}", translate: [45.099889, 0, 0], jointOrient: [0, 0, 7.899692]}
        - {name: "ankle${suffix}", parent: "knee${suffix}", translate: [42.107007, 0, 0], jointOrient: [0, 0, -67.520566]}
        - {name: "ball${suffix}", parent: "ankle${suffix}", translate: [13.416408, 0, 0]}
      transforms:
        - {name: "knee_pole${suffix}", type: locator, parent: "${parent}", translate: [10, -45, 40]}
      ik:
        - type: rotatePlane
          name: "leg_ik${suffix}"
          startJoint: "hip${suffix}"
          endJoint: "ankle${suffix}"
          poleVector: "knee_pole${suffix}"
          ikBlend: "${ikBlend}"
      meshes:
        - name: "leg_skin${suffix}"
          tube: {along: ["hip${suffix}", "knee${suffix}", "ankle${suffix}", "ball${suffix}"],
                 radius: [8, 5.5, 4, 3], ringsPerSegment: 6, sides: 12}
      deformers:
        - type: skinCluster
          mesh: "leg_skin${suffix}"
          influences: ["hip${suffix}", "knee${suffix}", "ankle${suffix}", "ball${suffix}"]
          weights: {along: ["hip${suffix}", "knee${suffix}", "ankle${suffix}", "ball${suffix}"]}
