# included by include_cycle.yaml: includes cycle_b, which includes this file again
include: [parts/cycle_b.yaml]
joints: [{name: a}]
