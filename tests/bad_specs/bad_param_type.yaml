# expect: parameter 'twists' of component 'arm' must be a int, got str 'three'
rigc: 1
name: bad_param_type
components:
  arm:
    params:
      twists: {type: int, default: 3, min: 1}
    body:
      joints:
        - {name: "elbow${suffix}"}
        - forEach: i
          range: [1, "${twists}"]
          item: {name: "twist_${i}${suffix}", parent: "elbow${suffix}"}
instances:
  - {component: arm, suffix: _L, params: {twists: three}}
