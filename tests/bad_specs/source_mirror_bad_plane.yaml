# expect: 7:50: error: mirror plane must be one of yz, xz, xy
rigc: 1
name: bad
components:
  arm: {body: {joints: [{name: "shoulder${suffix}", translate: [10, 0, 0]}]}}
instances:
  - {component: arm, suffix: _L, mirror: {plane: zy, replace: [_L, _R]}}
