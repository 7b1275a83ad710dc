# expect: 5:5 invalid spec: cannot name a state
btlang: 1
system:
  states:
    "x\u001b[31m": {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
controllers:
  c: "0"
tree:
  action: a
  controller: c
  success: x > 0
