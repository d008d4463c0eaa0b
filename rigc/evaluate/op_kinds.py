"""The static table of op kinds a compiled program may name, and the module defining each.

A `.rigc` file names its ops by kind only; loading imports exactly the modules
this table gives for the kinds it holds (so `rigc pose` of a program imports no
compiler), and a kind not in the table is a damaged or foreign file. The file
never chooses a Python module. A new op kind adds its line here
(tests/test_rig_data.py checks the table against every registered op class).
"""

from __future__ import annotations

OP_MODULES: dict[str, str] = {
    "aimConstraint": "rigc.ops.constraints",
    "attributeSources": "rigc.ops.sources",
    "beastSkeleton": "rigc.ops.beast",
    "blendShape": "rigc.ops.blend_shape",
    "boneProxy": "rigc.ops.sliding",
    "coneReader": "rigc.ops.pose_readers",
    "drivenKeys": "rigc.ops.driven_keys",
    "dynamicCurves": "rigc.ops.dynamic_curves",
    "expression": "rigc.ops.expressions",
    "ikRotatePlane": "rigc.ops.ik",
    "ikRotatePlaneBatch": "rigc.ops.ik",
    "ikSpline": "rigc.ops.ik_spline",
    "ikSplineBatch": "rigc.ops.ik_spline",
    "jiggle": "rigc.ops.jiggle",
    "meshSource": "rigc.ops.meshes",
    "muscle": "rigc.ops.muscle",
    "orientConstraint": "rigc.ops.constraints",
    "parentConstraint": "rigc.ops.constraints",
    "pointConstraint": "rigc.ops.constraints",
    "poleVectorConstraint": "rigc.ops.ik",
    "quaternionCurves": "rigc.ops.quaternion_curves",
    "rbfDriver": "rigc.ops.pose_readers",
    "scaleConstraint": "rigc.ops.constraints",
    "skinCluster": "rigc.ops.skin_cluster",
    "skinSliding": "rigc.ops.sliding",
    "spaceSwitchWeights": "rigc.ops.space_switch",
    "strandTube": "rigc.ops.dynamic_curves",
    "transform": "rigc.ops.transforms",
    "transformBatch": "rigc.ops.transforms",
    "twistDistribution": "rigc.ops.twist",
}
