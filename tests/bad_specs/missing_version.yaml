# expect: error: missing required field 'rigc'
name: bad
