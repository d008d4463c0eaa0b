# expect: note: instantiated here
rigc: 1
name: component_body_error
components:
  arm:
    body:
      joints:
        - {name: "elbow${suffix}", translate: [1, 0]}
instances:
  - {component: arm, suffix: _L}
