# expect: 8:1 invalid spec: 'dynamics' is not a key here: it belongs under `system:`
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
dynamics:
  x: u
regions:
  G: abs(x) <= 0.1
controllers:
  k: -x
tree:
  action: go
  controller: k
  success: G
