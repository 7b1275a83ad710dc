# expect: 15:9 invalid spec: a predicate is used where an expression is expected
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
  c: -k*(x > 0)
tree:
  sequence:
    - action: go
      controller: c
      success: G
