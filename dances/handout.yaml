# The dance of the course handout (Project 1, Part 5): wake up -> freeze -> dance -> freeze.
#
# Differences from the handout's node, all deliberate:
# - Segments are half-open [start, end): at t = 1 s the freeze already applies (the handout's
#   `t - ti <= 1` gives that instant to the stretch). The motion differs by one command period at most.
# - The handout's dance term sin(2*pi*now) reads the absolute clock, so its phase is arbitrary.
#   Here t is the time since the dance started; the dance segment starts at t = 3 s, a whole number of
#   periods, so the elbow enters and leaves it at zero velocity and returns to where it was.
# - The handout's final freeze lasts forever; here it is 1 s of zeros, after which the dance is done
#   and the commander keeps commanding zero.
#
# Predicted with xsarm_twist.core.choreography.predict_trajectory from the sleep pose
# [0, -1.88, 1.5, 0.8] rad (also where the Interbotix simulator starts), dt = 2 ms, no servo
# ramp (tests/core/test_choreography.py checks these numbers):
#   clearance [rad]   to lower limit            to upper limit
#   waist           3.1416 at t =  0.000 s     1.0416 at t = 10.000 s
#   shoulder        0.0573 at t =  0.000 s     2.7475 at t =  1.000 s
#   elbow           2.6118 at t =  1.000 s     0.1057 at t =  0.000 s
#   wrist_angle     2.5453 at t =  0.000 s     1.3468 at t =  0.000 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 1.7341 rad at t = 1.000 s (freeze), never crossed
#   peak |command| [rad/s]: waist 0.300, shoulder 1.000, elbow 1.000, wrist_angle 0.000 (limit 3.1415)
#   range of motion [rad]: waist 2.100, shoulder 1.000, elbow 1.000, wrist_angle 0.000
#   with a 0.3 s servo ramp (accel_time_s=0.3): singularity 1.7342 rad, smallest limit clearance 0.0573 rad
#   end pose: [2.1000, -0.8800, 0.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.175 m above base_link
# The wrist never moves and the waist only turns one way: use wave.yaml or figure_eight.yaml to
# exercise every joint.
name: handout
description: >-
  The course handout's dance: stretch the arm for 1 s, freeze until 3 s, turn the waist while the
  elbow oscillates at 1 Hz until 10 s, then freeze for 1 s.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: stretch
    duration: 1.0
    velocity: [0.0, 1.0, -1.0, 0.0]
  - name: freeze
    until: 3.0
    velocity: [0.0, 0.0, 0.0, 0.0]
  - name: dance
    until: 10.0
    velocity: [0.3, 0.0, "sin(2*pi*t)", 0.0]
  - name: freeze_end
    duration: 1.0
    velocity: [0.0, 0.0, 0.0, 0.0]
