# The repaired pendulum tree (specs/pendulum.yaml, docs/pendulum.md) for the loop that runs: the tree
# ticks every 0.01 s and each input is held until the next tick. What differs, and why:
#  - The safe set K is smooth: two parabolic braking constraints gR, gL >= 0 (no |v|), so a tick's
#    Taylor bound applies to them. Braking at u_b = 0.9 u_m plus a reaction distance c1*v keeps the
#    cart in K, and K lies inside the track |y| <= y_m: gR >= 0 gives y <= y_b + c1^2/(4 c2) = y_m.
#  - Within 1 of K's edge the safety law brakes at full force, which makes the nearer constraint
#    grow at a positive rate there: a held input cannot carry the state out before the next tick.
#  - S1'' lies 3 inside K (gR, gL >= 3): more than one tick's motion under any input, so the other
#    leaves, which run only in S1'', hand over to the safety leaf before they can reach K's edge.
btlang: 1
system:
  states:
    y: {bounds: [-60, 60]}
    v: {bounds: [-14, 14]}
    theta: {angle: true}
    omega: {bounds: [-10, 10]}
    J: {bounds: [0, 200], cost: true}
  inputs:
    u: {bounds: [-u_m, u_m]}
  params:
    u_m: 2
    alpha: 1                     # J is the elapsed time
    T: 30                        # cost threshold of C
    y_m: pi**2*(pi + u_m)        # track half-length
    v_m: pi*u_m
    v_o: sqrt(u_m*y_m)
    u_b: 9/5                     # the deceleration K is built on: 0.9 u_m, slack for the held input
    c1: 1                        # reaction distance per unit speed (s)
    c2: 1/(2*u_b)
    y_b: y_m - c1**2/(4*c2)      # so that K lies inside |y| <= y_m
    band: 1                      # within this of K's edge the safety law brakes
    margin: 3                    # S1'' lies this far inside K
  definitions:
    th_up: wrap(theta)                    # angle from upright
    phi: wrap(theta - pi)                 # angle from downright
    E: 0.5*omega**2 + cos(theta) - 1      # pendulum energy: 0 upright at rest, -2 downright
    gR: y_b - y - c1*v - c2*v**2          # right end: braking at u_b after c1 s still stops in time
    gL: y_b + y + c1*v - c2*v**2          # left end
    kR: c1 + 2*c2*v                       # d/dt gR = -v - kR*u
    kL: c1 - 2*c2*v                       # d/dt gL = v + kL*u
    V: >-
      4.0729*y**2 + 23.4787*v**2 + 36.8822*th_up**2 + 35.8184*omega**2
      + 2*(7.7943*y*v + 8.2668*y*th_up + 8.7943*y*omega + 24.8756*v*th_up + 27.5516*v*omega
      + 33.6699*th_up*omega)
    # Safety: exponentially stable at downright rest (eigenvalues -0.5, -0.38, -0.36 ± 0.63j)...
    u_nom: -0.1*y - 0.6*v + 0.25*sin(theta) + (1 + (E + 2))*omega*cos(theta)
    # ...except within `band` of K's edge, where it brakes at full force: the input that makes the
    # nearer constraint grow fastest, d/dt g >= c1*u_b > 0 on K's edge (docs/pendulum.md).
    u_brake: >-
      if gR <= gL then (if kR > 0 then -u_m else u_m) else (if kL > 0 then u_m else -u_m)
    w_rest: max(0, 1 - 20*(E + 2))        # 1 at downright rest, 0 once the swing has energy E > -1.95
  dynamics:
    y: v
    v: u
    theta: omega
    omega: sin(theta) - u*cos(theta)
    J: alpha + (1 - alpha)*u**2
regions:
  K: gR >= 0 and gL >= 0                              # braking-feasible: the safe set B1
  K_in: gR >= margin and gL >= margin                # S1'' stays here
  O: not K                                           # unsafe
  G: V <= 1                                          # goal: LQR Lyapunov ellipsoid about upright
  C: J >= T and K                                    # high cost (erratum 7: inside K)
  S1_in: abs(y) <= 0.5 and abs(v) <= 0.1 and abs(phi) <= 0.05 and abs(omega) <= 0.05
  S1_out: >-
    K_in and ((abs(y) <= y_m and abs(v) <= v_m and (G or C))
    or (abs(y) <= y_m/2 and abs(v) <= v_o and not (G or C)))
controllers:
  u_S: if min(gR, gL) <= band then u_brake else sat(u_nom, u_m)
  # Energy swing-up + LQR catch. The swing-up alone is 0 at downright rest, which lies in S1': from
  # there it would never start (a rest point, refuted exactly by check). Near E = -2 the weight w
  # replaces the cart-centring term by a push of 0.5, so no rest point is left outside G.
  u_MB: >-
    if abs(th_up) < 0.5 then sat(y + 4.0729*v + 8.7943*th_up + 8.2668*omega, u_m)
    else sat(5*E*omega*cos(theta) - (1 - w_rest)*0.05*y - 0.3*v + 0.5*w_rest, u_m)
  u_DD: {mlp: pendulum/mlp.npz, inputs: [y, v, sin(theta), cos(theta), omega], scale: u_m}
period: 0.01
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
  domain:
    v: [-14, 14]                 # inside K, |v| <= sqrt(y_b/c2) ≈ 13.4
  safety_equilibrium: {y: 0, v: 0, theta: pi, omega: 0}    # downright rest, inside S1'
  goal_equilibrium: {y: 0, v: 0, theta: 0, omega: 0}       # upright rest, inside G
  samples: 200
  horizon: 150
