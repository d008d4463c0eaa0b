# expect: 7:22: error: unknown key 'sufix' in an instance (did you mean 'suffix'?)
rigc: 1
name: bad
components:
  arm: {body: {joints: [{name: "shoulder${suffix}"}]}}
instances:
  - {component: arm, sufix: _L}
