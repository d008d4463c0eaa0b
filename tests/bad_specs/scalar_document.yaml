# expect: error: a spec must be a mapping of sections (got a str)
just a string
