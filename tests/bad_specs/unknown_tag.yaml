# expect: 4:14: error: YAML tag '!include' is not allowed
rigc: 1
name: bad
description: !include other.yaml
