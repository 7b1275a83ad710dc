# expect: 15:9 invalid spec: atan2() takes 2 arguments, got 1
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
  c: -k*atan2(x)
tree:
  sequence:
    - action: go
      controller: c
      success: G
