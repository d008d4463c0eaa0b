# expect: 2:1: error: a spec must be a mapping of sections (got a list)
- rigc: 1
- name: bad
