# expect: 12:5 invalid spec: dynamics given for 'w', which is not a state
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
    w: x
regions:
  G: abs(x) <= 0.1
controllers:
  c: -k*x
tree:
  sequence:
    - action: go
      controller: c
      success: G
