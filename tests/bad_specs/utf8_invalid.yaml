# expect: 4:17: error: file is not UTF-8 text
rigc: 1
name: bad
description: café au lait (Latin-1)
