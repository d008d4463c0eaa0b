# expect: unknown component 'leg' (did you mean 'legs'?)
rigc: 1
name: unknown_component
components:
  legs: {body: {joints: [{name: "hip${suffix}"}]}}
instances:
  - {component: leg, suffix: _L}
