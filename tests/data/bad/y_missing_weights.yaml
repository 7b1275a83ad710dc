# expect: 16:13 invalid spec: weights file 'nowhere.npz' does not exist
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
  nn: {mlp: nowhere.npz, inputs: [x]}
tree:
  sequence:
    - action: go
      controller: c
      success: G
