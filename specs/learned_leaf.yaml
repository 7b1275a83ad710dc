# A learned leaf with no contract and no clock. A cart on a rail (x' = u, |u| <= 1) must settle
# near x = 0; the leaf that does it is a small MLP cloned from a smooth law (specs/learned/:
# the weights, their provenance and the script that regenerates them). A learned controller
# promises nothing, so the tree keeps it where it can do no harm: it runs only in the core
# |x| <= 8, and a safety leaf with a proved contract brings the cart back there from anywhere on
# the rail. `btlang check` proves the tree safe (the MLP is never active near the ends of the
# rail, so the exterior-shell condition asks nothing of it) and reports convergence as unknown,
# naming the reason: the learned leaf has no contract, and no clock limits how long it runs.
# `btlang simulate` shows that it settles in practice: tested, not proved.
btlang: 1
system:
  states:
    x: {bounds: [-12, 12]}
  inputs:
    u: {bounds: [-1, 1]}
  dynamics:
    x: u
regions:
  O: abs(x) > 10          # off the rail
  core: abs(x) <= 8
  settled: abs(x) <= 1/2
controllers:
  to_core_law: sat(-x, 1)
  learned: {mlp: learned/mlp.npz, inputs: [x], scale: 1}
tree:
  sequence:
    - fallback:
        - condition: in_core
          success: core
        - action: to_core
          controller: to_core_law
          success: core
          fts: {from: not O, certificate: x**2, decrease: 1, safeguarding: true}   # the paper's safety-leaf promise
    - action: learned_leaf
      controller: learned
      success: settled
guarantees:
  unsafe: O
  goal: settled
  horizon: 30
