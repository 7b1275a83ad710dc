# expect: 14:6 invalid spec: cyclic definition: G -> H -> G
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
  G: abs(x) <= 0.1 and not H
  H: G or x > 0.5
controllers:
  c: -k*x
tree:
  sequence:
    - action: go
      controller: c
      success: G
