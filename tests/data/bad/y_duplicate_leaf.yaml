# expect: 21:15 invalid spec: duplicate node name 'go' (first at line 18)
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
    - action: go
      controller: c
      success: G
    - action: go
      controller: c
