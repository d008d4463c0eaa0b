# expect: error: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed
rigc: 1
name: bad
description: !!python/object/apply:os.system [id]
