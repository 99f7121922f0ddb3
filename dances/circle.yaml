# Circle: the gripper point traces a horizontal circle of radius 0.04 m at constant height and pitch,
# by resolved rate (a twist segment: docs/dances.md), between two joint-space moves.
#
# - rise/back move each joint by D in T = 4 s with v = D/T (1 - cos(2 pi s/T)) (peak 2D/T), from the
#   sleep pose to q = (0, 0.0796, 1.0402, -1.1198) rad, where the gripper point is at (0.20, 0, 0.10) m
#   in world with pitch 0, and back.
# - circle: one turn in 10 s at cruise (2 pi 0.04/10 = 25 mm/s) with a 1 s smooth speed ramp at each
#   end (11 s), centre 0.04 m to the arm's left (+y), counter-clockwise seen from above; the last
#   second holds the end point. Its joint velocities are chosen at each tick from the measured joint
#   positions (damped least squares on the task rows, feed-forward + 4/s x path error).
#
# Predicted with xsarm_twist.core.dance.predict_trajectory (the commander's control law driven with
# the predicted q) from the sleep pose [0, -1.88, 1.5, 0.8] rad, dt = 2 ms, no servo ramp
# (tests/core/dance/test_dance.py checks the table):
#   clearance [rad]   to lower limit            to upper limit
#   waist           3.1416 at t = 15.861 s     2.7468 at t = 11.122 s
#   shoulder        0.0573 at t = 21.000 s     1.5356 at t =  8.320 s
#   elbow           2.6470 at t =  8.320 s     0.1057 at t = 21.000 s
#   wrist_angle     0.4448 at t = 13.320 s     1.3468 at t =  0.000 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 1.7693 rad at t = 8.320 s (circle), never crossed
#   peak |command| [rad/s]: waist 0.153, shoulder 0.980, elbow 0.270, wrist_angle 0.960 (limit 3.1415)
#   with xs_sdk's 300 ms time profile and goal truncation: singularity 1.7733 rad, smallest limit clearance 0.0569 rad
#   end pose: [-0.0000, -1.8800, 1.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.123 m above base_link
#   circle path error (no ramp): largest 0.011 mm, pitch 0.0000 rad
#   circle path error (xs_sdk servo): largest 0.475 mm, pitch 0.0020 rad
name: circle
description: >
  Resolved rate: from the sleep pose the arm rises (joint segments) until the gripper point is at
  (0.20, 0, 0.10) m in world with pitch 0, settles, then traces a horizontal circle of radius 0.04 m
  (centre 0.04 m to its left, +y, counter-clockwise seen from above, one turn in 10 s after a 1 s
  speed ramp) at constant height and pitch, and goes back to the sleep pose.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: rise        # 4 s: each joint moves by its share of (0, 1.9596, -0.4598, -1.9198) rad
    duration: 4.0
    velocity: [0, "0.4899*(1 - cos(pi*s/2))", "-0.11495*(1 - cos(pi*s/2))", "-0.47995*(1 - cos(pi*s/2))"]
  - name: settle
    duration: 1.0
    velocity: [0, 0, 0, 0]
  - name: circle
    duration: 12.0
    twist:
      path: {circle: {radius: 0.04, period: 10.0, turns: 1.0, ramp: 1.0, center_direction: [0, 1, 0]}}
  - name: back
    duration: 4.0
    velocity: [0, "-0.4899*(1 - cos(pi*s/2))", "0.11495*(1 - cos(pi*s/2))", "0.47995*(1 - cos(pi*s/2))"]
  - name: rest
    duration: 1.0
    velocity: [0, 0, 0, 0]
