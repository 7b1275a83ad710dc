# expect: 9:10 invalid spec: 'x' is a state, which cannot be used in a param
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  params:
    k: 2*x
  dynamics:
    x: u
regions:
  G: abs(x) <= 0.1
controllers:
  c: -k*x
tree:
  sequence:
    - action: go
      controller: c
      success: G
