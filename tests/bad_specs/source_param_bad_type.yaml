# expect: 7:22: error: parameter 'twists': type must be one of float, int, str, bool, list
rigc: 1
name: bad
components:
  arm:
    params:
      twists: {type: double, default: 3}
    body: {joints: [{name: "shoulder${suffix}"}]}
instances:
  - {component: arm, suffix: _L}
