# expect: 14:74 invalid spec: tree.fts.safeguarding: Input should be a valid boolean, unable to interpret input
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
  fts: {from: abs(x) <= 1, certificate: x**2, decrease: 1, safeguarding: maybe}
  controller: c
  success: abs(x) <= 0.1
