# expect: 5:24 syntax error: unexpected character
btlang: 1
system:
  states:
    x: {bounds: [-1, 12:30:00]}
  inputs:
    u: {bounds: [-1, 0x1F]}
  dynamics:
    x: u
controllers:
  c: "0"
tree:
  action: a
  controller: c
  success: x > 0
