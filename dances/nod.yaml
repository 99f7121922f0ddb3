# Nod: the gripper tips down and up about its own point, which stays where it is: motion in the
# null space of the position rows of the task Jacobian, by resolved rate (twist segments with only a
# pitch rate: docs/dances.md), between two joint-space moves.
#
# - rise/back move each joint by D in T = 4 s with v = D/T (1 - cos(2 pi s/T)) (peak 2D/T), from the
#   sleep pose to q = (0, 0.0796, 1.0402, -1.1198) rad, where the gripper point is at (0.20, 0, 0.10) m
#   in world with pitch 0, and back.
# - nod: pitch(s) = A sin^3(pi s/6): 0 -> +0.4 rad (x axis tipped down) at s = 3 s -> 0 at 6 s
#   (A = 0.4 rad), then -> -0.1 rad at 9 s -> 0 at 12 s (A = 0.1 rad), then a second holding the
#   point. The pitch rate 3 A (pi/6) sin^2 cos (peak 0.24 rad/s) is smooth: zero at both ends and
#   where A switches (sin^2 = 0 there). The commanded point velocity is zero throughout.
#   Up is shorter than down: tipping up lowers the wrist below the point (0.1136 sin(0.1) = 11 mm
#   at -0.1 rad, still above the sleep pose's gripper height) and drives it towards its lower limit
#   (-1.7453 rad). Slow enough that even a commander that does not compensate the 300 ms servo
#   ramp stays within the check's 5 mm / 0.05 rad path rules (1.9 mm, 0.027 rad predicted).
# - What it shows: the waist never moves, and the wrist alone cannot do it. At pitch +0.4 rad the
#   wrist has turned +0.95 rad, the shoulder -0.31 and the elbow -0.24 rad (the three add up to the
#   pitch): the shoulder and elbow carry the wrist round an arc of radius 0.1136 m (wrist to
#   gripper point) so that the point stays put. At -0.1 rad the shoulder goes the other way
#   (+0.13 rad). Turning the wrist alone by 0.4 rad would swing the point by 2 (0.1136) sin(0.2)
#   = 45 mm.
#
# Predicted with xsarm_twist.core.dance.clearance_header (predict_trajectory with the commander's
# control law driven with the predicted q) from the sleep pose [0, -1.88, 1.5, 0.8] rad, dt = 2 ms,
# no servo ramp (tests/core/dance/test_dance.py checks the table):
#   clearance [rad]   to lower limit            to upper limit
#   waist           3.1416 at t =  0.000 s     3.1416 at t =  0.000 s
#   shoulder        0.0573 at t = 22.000 s     1.6554 at t = 14.001 s
#   elbow           2.9141 at t =  8.001 s     0.1057 at t = 22.000 s
#   wrist_angle     0.3974 at t = 14.001 s     1.3468 at t =  0.000 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 2.0363 rad at t = 8.001 s (nod), never crossed
#   peak |command| [rad/s]: waist 0.000, shoulder 0.980, elbow 0.230, wrist_angle 0.960 (limit 3.1415)
#   with xs_sdk's 300 ms time profile and goal truncation: singularity 2.0342 rad, smallest limit clearance 0.0572 rad
#   end pose: [0.0000, -1.8800, 1.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.123 m above base_link
#   nod path error (no ramp): largest 0.038 mm, pitch 0.0000 rad
#   nod path error (xs_sdk servo): largest 0.494 mm, pitch 0.0012 rad
name: nod
description: >
  Resolved rate, the position rows' null space: from the sleep pose the arm rises (joint segments)
  until the gripper point is at (0.20, 0, 0.10) m in world with pitch 0, settles, then nods the
  gripper about that point (down to pitch +0.4 rad and back in 6 s, then up to -0.1 rad and back
  in 6 s) while the point itself stays where it is, and goes back to the sleep pose.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: rise        # 4 s: each joint moves by its share of (0, 1.9596, -0.4598, -1.9198) rad
    duration: 4.0
    velocity: [0, "0.4899*(1 - cos(pi*s/2))", "-0.11495*(1 - cos(pi*s/2))", "-0.47995*(1 - cos(pi*s/2))"]
  - name: settle
    duration: 1.0
    velocity: [0, 0, 0, 0]
  - name: nod         # pitch(s) = A sin^3(pi s/6), A = 0.4 rad for s < 6 (down), 0.1 rad after (up); 12 s + 1 s hold
    duration: 13.0
    twist: {pitch: "(0.25 + 0.15*sign(sin(pi*s/6)))*3*(pi/6)*sin(pi*min(s, 12)/6)**2*cos(pi*min(s, 12)/6)"}
  - name: back
    duration: 4.0
    velocity: [0, "-0.4899*(1 - cos(pi*s/2))", "0.11495*(1 - cos(pi*s/2))", "0.47995*(1 - cos(pi*s/2))"]
  - name: rest
    duration: 1.0
    velocity: [0, 0, 0, 0]
