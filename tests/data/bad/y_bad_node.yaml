# expect: 18:7 invalid spec: tree.sequence.0: a tree node needs one of the keys: sequence, fallback
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  params:
    k: 2
  dynamics:
    x: u
regions:
  G: abs(x) <= 0.1
controllers:
  c: -k*x
tree:
  sequence:
    - acton: go
      controller: c
      success: G
