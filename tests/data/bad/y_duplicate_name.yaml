# expect: 14:3 invalid spec: 'k' is already defined as a param (line 9)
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
  k: x > 0
controllers:
  c: -k*x
tree:
  sequence:
    - action: go
      controller: c
      success: G
