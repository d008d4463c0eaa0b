include: [parts/cycle_a.yaml]
