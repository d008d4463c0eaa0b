# expect: error: YAML tag 'tag:yaml.org,2002:binary' is not allowed
rigc: 1
name: bad
description: !!binary aGVsbG8=
