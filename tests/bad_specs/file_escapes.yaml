# expect: error: file reference '../../etc/passwd' escapes the spec's folder
rigc: 1
name: bad
meshes:
  - {name: m, file: ../../etc/passwd}
