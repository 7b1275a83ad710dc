# expect: 13:12 invalid spec: cannot name a node
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
controllers:
  c: "0"
tree:
  action: "a\"];\nevil [label=\"x"
  controller: c
  success: x > 0
