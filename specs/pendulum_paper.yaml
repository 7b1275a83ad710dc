# The paper's Section V example (Sprague & Ögren), written as literally as the paper allows.
# Errata 1–3 of the paper (docs/pendulum.md) are read as corrected: O is the outside of the (y, v) box, the
# velocity bound is sqrt(u_m*y_m), and the data-driven / model-based labels are the right way round.
# Everything else is the paper's, including what `btlang check` is expected to refute
# (S1' is a single rest state, the PD safety law leaves the pendulum undamped, the (y, v) box is
# not invariant, C = {J >= T} reaches into O). The repaired design is specs/pendulum.yaml.
btlang: 1
system:
  states:
    y: {bounds: [-60, 60]}          # cart position; the track is |y| <= y_m ≈ 50.7
    v: {bounds: [-25, 25]}          # cart velocity
    theta: {angle: true}            # pole angle, clockwise from upright
    omega: {bounds: [-10, 10]}      # pole angular velocity
    J: {bounds: [0, 200], cost: true}   # accumulated running cost
  inputs:
    u: {bounds: [-u_m, u_m]}
  params:
    u_m: 2                          # input bound (paper: u in [-u_m, u_m])
    alpha: 1                        # running cost L = alpha + (1 - alpha) u^2; 1 makes J the time
    T: 30                           # cost threshold of C; not given in the paper (chosen)
    y_m: pi**2*(pi + u_m)           # Srinivasan's cart bound from downright rest
    v_m: pi*u_m                     # Srinivasan's velocity bound
    v_o: sqrt(u_m*y_m)              # braking bound (erratum 1: sqrt(u_m y_m), not sqrt(u y_m))
    k_y: 1                          # safety PD gains: not given in the paper; (1, 2) makes the
    k_v: 2                          #   cart a critically damped double integrator
    mb_kx: 0.05                     # Srinivasan et al.'s swing-up gains
    mb_kv: 0.3
    mb_kth: 10
    mb_kom: 8
  definitions:
    th_up: wrap(theta)              # angle from upright in (-pi, pi]
    # Lyapunov function of the LQR about upright; G is its unit sublevel set.
    # The paper leaves G's size open ("where upright is locally exponentially stable").
    V: >-
      4.0729*y**2 + 23.4787*v**2 + 36.8822*th_up**2 + 35.8184*omega**2
      + 2*(7.7943*y*v + 8.2668*y*th_up + 8.7943*y*omega + 24.8756*v*th_up + 27.5516*v*omega
      + 33.6699*th_up*omega)
  dynamics:
    y: v
    v: u
    theta: omega
    omega: sin(theta) - u*cos(theta)
    J: alpha + (1 - alpha)*u**2
regions:
  G: V <= 1                                          # goal: around the upright rest state
  C: J >= T                                          # high cost (paper: R^4 x [T, inf))
  O: abs(y) > y_m or abs(v) > v_o                    # unsafe: outside the (y, v) box (erratum 1)
  S1_in: y == 0 and v == 0 and cos(theta) == -1 and omega == 0   # S1': downright rest, a single point
  S1_out: >-
    (abs(y) <= y_m and abs(v) <= v_m and (G or C))
    or (abs(y) <= y_m/2 and abs(v) <= v_o and not (G or C))
controllers:
  # Implementation 3: PD on the cart inside S1'', full thrust towards the centre outside.
  u_S: if S1_out then -k_y*y - k_v*v else -u_m*sign(y)
  # Srinivasan et al. (2002): energy swing-up with the gains above.
  u_MB: sat((sin(theta) + mb_kth*th_up + mb_kom*omega + mb_kth*atan(mb_kx*y + mb_kv*v))/cos(theta), u_m)
  # Implementation 4: MLP 3 x 50 softplus, output u_m*tanh, trained from optimal trajectories
  # (`btlang train specs/pendulum_paper.yaml`). The angle enters as sin and cos: a raw angle is
  # ambiguous on the circle and the swing-up data start exactly at theta = pi.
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
  safety_equilibrium: {y: 0, v: 0, theta: pi, omega: 0}   # the paper's S1': downright rest
  goal_equilibrium: {y: 0, v: 0, theta: 0, omega: 0}      # upright rest
  # B5 (where the model-based leaf is FTS) is not given in the paper.
