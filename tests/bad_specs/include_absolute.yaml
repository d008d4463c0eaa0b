# expect: include '/etc/hostname' is absolute
rigc: 1
name: include_absolute
include: [/etc/hostname]
