# The repaired pendulum example: the paper's tree and regions, with its errata (docs/pendulum.md)
# fixed. What changed, and why:
#  - O is the complement of the braking-feasible set K (erratum 5): a (y, v) box is not invariant
#    for a double integrator with bounded acceleration; K = {|y| <= y_m, |s| <= y_m} with the
#    braking point s = y + v|v|/(2 u_m) is.
#  - The safety law damps the pendulum towards downright rest (erratum 4: the paper's PD law leaves
#    it undamped, eigenvalues ±i) and passes through a braking filter that keeps the state in K.
#  - S1' is a small box around downright rest instead of a single point (erratum 4).
#  - S1'' is the paper's, intersected with K; C = {J >= T} ∩ K (erratum 7).
#  - The model-based law is energy swing-up + LQR catch (Srinivasan's reconstruction fails from
#    wider starts); G is the LQR Lyapunov ellipsoid.
btlang: 1
system:
  states:
    y: {bounds: [-60, 60]}
    v: {bounds: [-25, 25]}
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
    gamma: 1                     # braking filter: d/dt (y_m - s) >= -gamma (y_m - s)
    v_eps: 0.01
  definitions:
    th_up: wrap(theta)                    # angle from upright
    phi: wrap(theta - pi)                 # angle from downright
    E: 0.5*omega**2 + cos(theta) - 1      # pendulum energy: 0 upright at rest, -2 downright
    s: y + v*abs(v)/(2*u_m)               # where the cart stops under full braking
    V: >-
      4.0729*y**2 + 23.4787*v**2 + 36.8822*th_up**2 + 35.8184*omega**2
      + 2*(7.7943*y*v + 8.2668*y*th_up + 8.7943*y*omega + 24.8756*v*th_up + 27.5516*v*omega
      + 33.6699*th_up*omega)
    # Safety: exponentially stable at downright rest (eigenvalues -0.5, -0.38, -0.36 ± 0.63j)...
    u_nom: -0.1*y - 0.6*v + 0.25*sin(theta) + (1 + (E + 2))*omega*cos(theta)
    # ...filtered so that braking stays feasible (a barrier condition on y_m - s and y_m + s).
    u_hi: u_m*(gamma*(y_m - s)/max(v, v_eps) - 1)
    u_lo: -u_m*(gamma*(y_m + s)/max(-v, v_eps) - 1)
    w_rest: max(0, 1 - 20*(E + 2))        # 1 at downright rest, 0 once the swing has energy E > -1.95
  dynamics:
    y: v
    v: u
    theta: omega
    omega: sin(theta) - u*cos(theta)
    J: alpha + (1 - alpha)*u**2
regions:
  K: abs(y) <= y_m and abs(s) <= y_m                 # braking-feasible: the safe set B1
  O: not K                                           # unsafe
  G: V <= 1                                          # goal: LQR Lyapunov ellipsoid about upright
  C: J >= T and K                                    # high cost (erratum 7: inside K)
  S1_in: abs(y) <= 0.5 and abs(v) <= 0.1 and abs(phi) <= 0.05 and abs(omega) <= 0.05
  S1_out: >-
    K and ((abs(y) <= y_m and abs(v) <= v_m and (G or C))
    or (abs(y) <= y_m/2 and abs(v) <= v_o and not (G or C)))
controllers:
  u_S: sat(clip(u_nom, u_lo, u_hi), u_m)
  # Energy swing-up + LQR catch. The swing-up alone is 0 at downright rest, which lies in S1': from
  # there it would never start (a rest point, refuted exactly by check). Near E = -2 the weight w
  # replaces the cart-centring term by a push of 0.5, so no rest point is left outside G.
  u_MB: >-
    if abs(th_up) < 0.5 then sat(y + 4.0729*v + 8.7943*th_up + 8.2668*omega, u_m)
    else sat(5*E*omega*cos(theta) - (1 - w_rest)*0.05*y - 0.3*v + 0.5*w_rest, u_m)
  u_DD: {mlp: pendulum/mlp.npz, inputs: [y, v, sin(theta), cos(theta), omega], scale: u_m}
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
    v: [-21, 21]                 # inside K, |v| <= 2 sqrt(u_m y_m) ≈ 20.1
  safety_equilibrium: {y: 0, v: 0, theta: pi, omega: 0}    # downright rest, inside S1'
  goal_equilibrium: {y: 0, v: 0, theta: 0, omega: 0}       # upright rest, inside G
  samples: 200
  horizon: 150
