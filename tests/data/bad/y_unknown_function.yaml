# expect: 15:9 invalid spec: unknown function 'sinh'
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
  c: -k*sinh(x)
tree:
  sequence:
    - action: go
      controller: c
      success: G
