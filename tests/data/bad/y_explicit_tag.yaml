# expect: 5:22 syntax error: explicit YAML tags
btlang: 1
system:
  states:
    x: {bounds: [-1, !!binary "MQ=="]}
