# expect: error: file reference '/etc/passwd' is absolute
rigc: 1
name: bad
meshes:
  - {name: m, file: /etc/passwd}
