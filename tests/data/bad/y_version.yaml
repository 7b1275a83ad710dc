# expect: 2:9 invalid spec: this spec says it is btlang version 2; this btlang reads version 1
btlang: 2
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
