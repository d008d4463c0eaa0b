# expect: 4:14: error: file is not UTF-8 text
rigc: 1
name: bad
description: í € (an encoded surrogate)
