# expect: 17:5 invalid spec: unknown key 'speed'
btlang: 1
system:
  states:
    x: {bounds: [-1, 1]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
controllers:
  c: sat(-2*x, 1)
tree:
  action: go
  controller: c
  success: abs(x) <= 0.1
  fts:
    speed: 1
    from: abs(x) <= 1
    certificate: x**2
