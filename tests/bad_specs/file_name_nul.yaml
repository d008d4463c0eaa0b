# expect: error: strings in specs may not contain control characters (found '\x00')
rigc: 1
name: bad
meshes:
  - {name: m, file: "ok.obj\0../../etc/passwd"}
