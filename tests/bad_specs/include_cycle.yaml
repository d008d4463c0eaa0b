# expect: parts/cycle_a.yaml -> 
rigc: 1
name: include_cycle
include: [parts/cycle_a.yaml]
