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
      # Ranking certificate written by `btlang certify specs/double_integrator.yaml --leaf safety`
      # (a degree-6 polynomial fitted by an LP); `btlang check` only verifies it.
      fts: {from: not O, certificate: (3733/306250)*v**2 + (443167/343000000)*v**3 + (161233/48020000)*v**4 - (140873/1680700000)*v**5 + (100/117649)*v**6 + (22141/1200000)*x**2 - (1043/18000000)*x**3 + (11687/230400000)*x**4 + (27589/62208000000)*x**5 + (565733/298598400000)*x**6 + (269321/42000000)*v*x + (411/2000000)*v*x**2 + (261853/120960000)*v*x**3 - (435277/145152000000)*v*x**4 - (27259/1935360000)*v*x**5 + (699361/588000000)*x*v**2 + (45947/7056000)*v**2*x**2 - (12883/705600000)*v**2*x**3 + (243169/10160640000)*v**2*x**4 + (165773/13720000)*x*v**3 - (42433/1234800000)*v**3*x**2 - (25/148176)*v**3*x**3 - (15717/120050000)*x*v**4 + (786577/3457440000)*v**4*x**2 + (25/50421)*x*v**5, rate: 9/100}
    - fallback:
        - condition: high_cost
          success: C
        - action: data_driven
          controller: u_DD
          success: G
    - action: model_based
      controller: u_MB
      success: G
      # Its turn ends: from S1'' it reaches G or leaves S1'' (then the safety leaf runs). Written by
      # `btlang certify specs/double_integrator.yaml --leaf model_based --from S1_out --exits`.
      fts: {from: S1_out, certificate: (453771/24500000)*v**2 + (510233/3430000000)*v**3 + (634821/24010000)*v**4 + (750823/14400000)*x**2 + (9731/144000000)*x**3 - (303073/2073600000)*x**4 + (451033/8400000)*v*x - (713/40320000)*v*x**2 + (959221/1209600000)*v*x**3 + (4553/16800000)*x*v**2 + (138251/11760000)*v**2*x**2 + (25/1029)*x*v**3, rate: 9/50, exits: true}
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
