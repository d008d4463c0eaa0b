# expect: error: file reference 'sub/../../../etc/passwd.obj' escapes the spec's folder
rigc: 1
name: bad
meshes:
  - {name: m, file: sub/../../../etc/passwd.obj}
