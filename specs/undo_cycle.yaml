# Two leaves that undo each other: `right` drives the cart to x >= 2, and once it has succeeded
# the sequence runs `left`, which drives it back to x <= -2, which makes `right` active again.
# Each leaf keeps its own contract, and the tree is safe, but the leaf graph has the cycle
# right -> left -> right: `btlang check` reports it (convergence unknown), and
# `btlang simulate specs/undo_cycle.yaml --x0 x=-6` shows the cycling (chattering at x = 2).
btlang: 1
system:
  states:
    x: {bounds: [-12, 12]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
regions:
  O: abs(x) > 10
  settled: abs(x) <= 1/2
  at_right: x >= 2
  at_left: x <= -2
controllers:
  push_right: sat(3 - x, 1)        # towards x = 3
  push_left: sat(-3 - x, 1)        # towards x = -3
tree:
  sequence:
    - action: right
      controller: push_right
      success: at_right
      fts: {from: not O, certificate: -x, decrease: 1/2}
    - action: left
      controller: push_left
      success: at_left
      fts: {from: not O, certificate: x, decrease: 1/2}
guarantees:
  unsafe: O
  goal: settled
  horizon: 30
