# expect: 17:6 invalid spec: controller 'd' gives one expression but the system has 2 inputs
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
    w: {bounds: [-1, 1]}
  params:
    k: 2
  dynamics:
    x: u
regions:
  G: abs(x) <= 0.1
controllers:
  c: {outputs: {u: -k*x, w: 0}}
  d: -x
tree:
  sequence:
    - action: go
      controller: c
      success: G
