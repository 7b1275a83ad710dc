# A second example, not a cart-pole: a cart on a track (double integrator, |u| <= 1) must come to
# rest at the origin. The "data-driven" leaf is deliberately poor: it pushes the cart towards the
# wall. The tree's structure and guarantees are the paper's; `btlang check` establishes them.
btlang: 1
system:
  states:
    x: {bounds: [-12, 12]}        # position
    v: {bounds: [-7, 7]}          # velocity (K needs |v| <= sqrt(40) < 7)
    J: {bounds: [0, 100], cost: true}
  inputs:
    u: {bounds: [-u_m, u_m]}
  params:
    u_m: 1
    L: 10                         # track half-length
    T: 20                         # cost threshold (J is time)
    gamma: 1
    v_eps: 0.01
  definitions:
    s: x + v*abs(v)/(2*u_m)       # braking point
    V: 1.5*x**2 + x*v + v**2      # Lyapunov function of u = -x - v (P solves A'P + PA = -I)
    u_hi: u_m*(gamma*(L - s)/max(v, v_eps) - 1)
    u_lo: -u_m*(gamma*(L + s)/max(-v, v_eps) - 1)
  dynamics:
    x: v
    v: u
    J: 1
regions:
  K: abs(x) <= L and abs(s) <= L          # braking-feasible
  O: not K
  G: V <= 0.5
  C: J >= T and K
  S1_in: abs(x) <= 0.05 and abs(v) <= 0.05
  S1_out: K and abs(x) <= L/2 and abs(v) <= 2
controllers:
  u_S: sat(clip(-x - v, u_lo, u_hi), u_m)     # PD to rest, through the braking filter
  u_MB: sat(-x - v, u_m)
  u_DD: sat(0.6 + 0.05*x, u_m)                # "learned", and bad: drives the cart away
tree:
  sequence:
    - action: safety
      controller: u_S
      success: {switching: {inner: S1_in, outer: S1_out}}
      failure: O
    - fallback:
        - condition: high_cost
          success: C
        - action: data_driven
          controller: u_DD
          success: G
    - action: model_based
      controller: u_MB
      success: G
guarantees:
  theorem: switching
  unsafe: O
  goal: G
  high_cost: C
  roles: {safety: safety, high_cost: high_cost, data_driven: data_driven, model_based: model_based}
  safety_equilibrium: {x: 0, v: 0}
  goal_equilibrium: {x: 0, v: 0}
  samples: 200
  horizon: 60
