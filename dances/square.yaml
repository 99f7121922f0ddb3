# Square: the gripper point traces a horizontal square of side 0.06 m at constant height and pitch,
# by resolved rate (a twist segment: docs/dances.md), between two joint-space moves.
#
# - rise/back move each joint by D in T = 4 s with v = D/T (1 - cos(2 pi s/T)) (peak 2D/T), from the
#   sleep pose to q = (0, 0.0796, 1.0402, -1.1198) rad, where the gripper point is at (0.20, 0, 0.10) m
#   in world with pitch 0, and back.
# - square: four straight edges of 0.06 m, first away from the base (+x), counter-clockwise seen from
#   above, corners (0.20, 0), (0.26, 0), (0.26, 0.06), (0.20, 0.06) m. Each edge is its own line at
#   20 mm/s cruise with a 0.5 s smooth speed ramp (smoothstep rate, zero acceleration at both ends) at
#   each end, so the point comes to rest at every corner and turns there standing still (3.5 s per
#   edge, 14 s; the last second holds the start corner). Without the ramp (ramp: 0) the velocity
#   would turn by 90 degrees within one tick: the check refuses that (the servo-lag lead of a
#   velocity step would command the elbow past its velocity limit).
#   Joint velocities are chosen at each tick from the measured joint positions (damped least squares
#   on the task rows, feed-forward + 4/s x path error).
#
# Predicted with xsarm_twist.core.dance.clearance_header (predict_trajectory with the commander's
# control law driven with the predicted q) from the sleep pose [0, -1.88, 1.5, 0.8] rad, dt = 2 ms,
# no servo ramp (tests/core/dance/test_dance.py checks the table):
#   clearance [rad]   to lower limit            to upper limit
#   waist           3.1416 at t =  0.000 s     2.8501 at t = 15.501 s
#   shoulder        0.0573 at t = 24.000 s     1.3832 at t = 12.001 s
#   elbow           2.3392 at t = 12.001 s     0.1057 at t = 24.000 s
#   wrist_angle     0.6255 at t = 18.821 s     1.3468 at t =  0.000 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 1.4615 rad at t = 12.001 s (square), never crossed
#   peak |command| [rad/s]: waist 0.100, shoulder 0.980, elbow 0.273, wrist_angle 0.960 (limit 3.1415)
#   with xs_sdk's 300 ms time profile and goal truncation: singularity 1.4643 rad, smallest limit clearance 0.0572 rad
#   end pose: [0.0000, -1.8800, 1.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.123 m above base_link
#   square path error (no ramp): largest 0.006 mm, pitch 0.0000 rad
#   square path error (xs_sdk servo): largest 0.733 mm, pitch 0.0014 rad
name: square
description: >
  Resolved rate: from the sleep pose the arm rises (joint segments) until the gripper point is at
  (0.20, 0, 0.10) m in world with pitch 0, settles, then traces a horizontal square of side 0.06 m
  (first edge away from the base, +x, counter-clockwise seen from above, 20 mm/s along each edge with a
  0.5 s smooth speed ramp into and out of every corner) at constant height and pitch, and goes back
  to the sleep pose.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: rise        # 4 s: each joint moves by its share of (0, 1.9596, -0.4598, -1.9198) rad
    duration: 4.0
    velocity: [0, "0.4899*(1 - cos(pi*s/2))", "-0.11495*(1 - cos(pi*s/2))", "-0.47995*(1 - cos(pi*s/2))"]
  - name: settle
    duration: 1.0
    velocity: [0, 0, 0, 0]
  - name: square
    duration: 15.0
    twist:
      path: {square: {side: 0.06, speed: 0.02, ramp: 0.5, first_edge: [1, 0, 0]}}
  - name: back
    duration: 4.0
    velocity: [0, "-0.4899*(1 - cos(pi*s/2))", "0.11495*(1 - cos(pi*s/2))", "0.47995*(1 - cos(pi*s/2))"]
  - name: rest
    duration: 1.0
    velocity: [0, 0, 0, 0]
