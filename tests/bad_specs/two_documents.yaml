# expect: error: a spec file holds one YAML document, found several
rigc: 1
name: bad
---
rigc: 1
