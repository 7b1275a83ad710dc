# expect: 19:16 invalid spec: a condition's success region cannot switch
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
    - condition: ok
      success: {switching: {inner: G, outer: x > 0}}
