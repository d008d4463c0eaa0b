# The creature's arm, written once for the left side (+X) and mirrored.
# Scenario 4's shoulder (specs/shoulder.yaml: its numbers, rest T pose) plus
# scenario 3's forearm twist node and scenario 2's bicep influence:
# * clavicle: a one-bone rotate-plane IK (clav -> clav_end) whose handle sits
#   on the arm joint, pole vector constrained to clav_pole in the neck;
# * scapula: counter-rotates by -2x the half of the clavicle's Y rotation
#   (clav_half: Y-only orient constraint, 50/50 with clav_rest);
# * shoulder: a 12-joint spline-IK chain through its rest positions, its
#   curve skinned to the clavicle and the arm; its twist is 75% of the arm's
#   roll (arm_half: X-only orient constraint, doubled back);
# * forearm: the wrist's roll spread over three twist joints (0.9/0.5/0.2);
# * bicep: a lofted muscle (shoulder -> elbow) as a skin influence.
# `${parent}` is the world-aligned joint the arm hangs from (the chest).
components:
  arm:
    params:
      upper: {type: float, default: 28, min: 5}
      fore: {type: float, default: 25, min: 5}
    body:
      joints:
        - {name: "clav${suffix}", translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
        - {name: "clav_end${suffix}", parent: "clav${suffix}", translate: [15.165751, 0, 0]}
        - {name: "scapula${suffix}", parent: "clav${suffix}"}
        - {name: "clav_rest${suffix}", translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
        - {name: "clav_half${suffix}", translate: [2, 6, 4], jointOrient: [-6.846861, 19.249975, 12.094757]}
        - {name: "arm${suffix}", translate: [16, 9, -1]}
        - {name: "elbow${suffix}", parent: "arm${suffix}", translate: ["${upper}", 0, 0]}
        - {name: "wrist${suffix}", parent: "elbow${suffix}", translate: ["${fore}", 0, 0]}
        - {name: "hand${suffix}", parent: "wrist${suffix}", translate: [8, 0, 0]}
        - {name: "twist_1${suffix}", parent: "elbow${suffix}", translate: ["${fore * .75}", 0, 0]}
        - {name: "twist_2${suffix}", parent: "elbow${suffix}", translate: ["${fore * .5}", 0, 0]}
        - {name: "twist_3${suffix}", parent: "elbow${suffix}", translate: ["${fore * .25}", 0, 0]}
        - {name: "arm_rest${suffix}", translate: [16, 9, -1]}
        - {name: "arm_half${suffix}", translate: [16, 9, -1]}
        # the spline chain (X axes point back along the chain, towards the neck)
        - {name: "sh_1${suffix}", translate: [3, 6, 2], jointOrient: [-180, -10.527804, -164.168313]}
        - {name: "sh_2${suffix}", parent: "sh_1${suffix}", translate: [-3.590337, 0, 0], jointOrient: [-0.633493, -1.810784, 3.429254]}
        - {name: "sh_3${suffix}", parent: "sh_2${suffix}", translate: [-3.590618, 0, 0], jointOrient: [-0.440818, -1.536884, 2.893469]}
        - {name: "sh_4${suffix}", parent: "sh_3${suffix}", translate: [-3.591275, 0, 0], jointOrient: [-0.301156, -1.307404, 2.407696]}
        - {name: "sh_5${suffix}", parent: "sh_4${suffix}", translate: [-3.589447, 0, 0], jointOrient: [-0.211067, -1.135617, 2.069131]}
        - {name: "sh_6${suffix}", parent: "sh_5${suffix}", translate: [-3.590424, 0, 0], jointOrient: [-0.144967, -0.974542, 1.766936]}
        - {name: "sh_7${suffix}", parent: "sh_6${suffix}", translate: [-3.591096, 0, 0], jointOrient: [-0.100804, -0.877423, 1.551916]}
        - {name: "sh_8${suffix}", parent: "sh_7${suffix}", translate: [-3.590865, 0, 0], jointOrient: [-0.067326, -0.764951, 1.357421]}
        - {name: "sh_9${suffix}", parent: "sh_8${suffix}", translate: [-3.589395, 0, 0], jointOrient: [-0.043935, -0.671122, 1.212806]}
        - {name: "sh_10${suffix}", parent: "sh_9${suffix}", translate: [-3.591563, 0, 0], jointOrient: [-0.026196, -0.606079, 1.069084]}
        - {name: "sh_11${suffix}", parent: "sh_10${suffix}", translate: [-3.591559, 0, 0], jointOrient: [-0.013589, -0.542119, 0.976137]}
        - {name: "sh_12${suffix}", parent: "sh_11${suffix}", translate: [-3.588911, 0, 0]}
      transforms:
        - {name: "clav_pole${suffix}", type: locator, parent: "${parent}", translate: [4, 18, 1]}
      constraints:
        - {type: orient, driven: "arm_half${suffix}", targets: ["arm${suffix}", "arm_rest${suffix}"], axes: [x]}
        - {type: orient, driven: "clav_half${suffix}", targets: ["clav${suffix}", "clav_rest${suffix}"], axes: [y]}
      ik:
        - type: spline
          name: "shoulder_ik${suffix}"
          startJoint: "sh_1${suffix}"
          endJoint: "sh_12${suffix}"
          curve:
            through: chain
            skin: {influences: ["clav${suffix}", "arm${suffix}"], weights: auto}
        - type: rotatePlane
          name: "clav_ik${suffix}"
          startJoint: "clav${suffix}"
          endJoint: "clav_end${suffix}"
          parent: "arm${suffix}"
          translate: [0, 0, 0]
          poleVector: "clav_pole${suffix}"
      twist:
        - name: "forearm_twist${suffix}"
          driver: "wrist${suffix}"
          axis: x
          joints: ["twist_1${suffix}", "twist_2${suffix}", "twist_3${suffix}"]
          multipliers: [0.9, 0.5, 0.2]
      expressions: |
        shoulder_ik${suffix}.twist = (arm_half${suffix}.rotateX * -2) *.75 ;
        scapula${suffix}.rotateY = clav_half${suffix}.rotateY * -2;
      muscles:
        - name: "bicep${suffix}"
          sections:
            - {name: "bicep_origin${suffix}", parent: "arm${suffix}", translate: [6, 0, 2.2], circle: {radius: 1.2}}
            - {name: "bicep_belly${suffix}", parent: "arm${suffix}", translate: [17, 0, 2.1], circle: {radius: 1.7}}
            - {name: "bicep_insertion${suffix}", parent: "elbow${suffix}", translate: [5, 0, 1.6], circle: {radius: 0.9}}
          tessellation: {u: 8, v: 10}
      meshes:
        - name: "arm_skin${suffix}"
          tube:
            along: ["sh_1${suffix}", "sh_2${suffix}", "sh_3${suffix}", "sh_4${suffix}", "sh_5${suffix}",
                    "sh_6${suffix}", "sh_7${suffix}", "sh_8${suffix}", "sh_9${suffix}", "sh_10${suffix}",
                    "sh_11${suffix}", "sh_12${suffix}", "elbow${suffix}", "twist_3${suffix}",
                    "twist_2${suffix}", "twist_1${suffix}", "wrist${suffix}", "hand${suffix}"]
            radius: [3, 3.5, 4.2, 5, 5.6, 6, 6, 5.8, 5.5, 5.2, 4.9, 4.6, 4.4, 4, 3.7, 3.4, 3.2, 2.6]
            ringsPerSegment: 2
            sides: 12
        - name: "scapula_plate${suffix}"
          capsule: {radius: 2.5, length: 8, axis: y, center: [9, 137, -7], rings: 3, sides: 8}
      deformers:
        - type: skinCluster
          mesh: "arm_skin${suffix}"
          influences: ["sh_1${suffix}", "sh_2${suffix}", "sh_3${suffix}", "sh_4${suffix}", "sh_5${suffix}",
                       "sh_6${suffix}", "sh_7${suffix}", "sh_8${suffix}", "sh_9${suffix}", "sh_10${suffix}",
                       "sh_11${suffix}", "sh_12${suffix}", "elbow${suffix}", "twist_3${suffix}",
                       "twist_2${suffix}", "twist_1${suffix}", "wrist${suffix}", "hand${suffix}",
                       "bicep${suffix}"]
          weights: auto
        - type: skinCluster
          mesh: "scapula_plate${suffix}"
          influences: ["scapula${suffix}"]
          weights: auto
