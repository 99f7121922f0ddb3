# Figure eight: raise the arm and trace a figure eight (a 1:2 Lissajous curve) with the gripper,
# three times, then return to exactly where the dance started.
#
# The curve, in joint space, with phase theta and offsets from the raised pose R:
#   waist = 0.6 sin(theta), shoulder = -0.15 sin(2 theta), elbow = 0.2 sin(2 theta),
#   wrist_angle = 0.3 sin(2 theta); so v_joint = d(joint)/d(theta) * theta_dot.
# A figure eight never stops, so the phase speeds up and slows down smoothly instead:
#   enter (2 s): theta = omega s^2/4,              theta_dot = omega s/2
#   loops (10 s): theta = omega (1 + s),            theta_dot = omega
#   exit (2 s):  theta = 11 omega + omega (s - s^2/4), theta_dot = omega (1 - s/2)
# with omega = pi/2 rad/s (a 4 s figure eight). theta runs from 0 to 6 pi (three eights), so the exit
# ends at R at rest, and every velocity is continuous across the segment boundaries.
# rise/home move by D in T = 4 s with v = D/T (1 - cos(2 pi s/T)). Net displacement is zero.
# The elbow swings between -0.64 and -1.04 rad: within 0.194 rad of the straight-arm singularity
# (elbow -1.2341 rad) at the bottom of each eight, never reaching it.
#
# Predicted with xsarm_twist.core.choreography.predict_trajectory from the sleep pose
# [0, -1.88, 1.5, 0.8] rad (also where the Interbotix simulator starts), dt = 2 ms, no servo
# ramp (tests/core/test_choreography.py checks these numbers):
#   clearance [rad]   to lower limit            to upper limit
#   waist           2.5416 at t =  8.500 s     2.5416 at t = 14.500 s
#   shoulder        0.0573 at t =  0.000 s     2.0175 at t = 17.086 s
#   elbow           1.0718 at t = 17.086 s     0.1057 at t =  0.000 s
#   wrist_angle     2.0453 at t = 17.086 s     1.2468 at t =  5.914 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 0.1941 rad at t = 17.086 s (exit), never crossed
#   peak |command| [rad/s]: waist 0.942, shoulder 0.790, elbow 1.170, wrist_angle 0.942 (limit 3.1415)
#   range of motion [rad]: waist 1.200, shoulder 1.730, elbow 2.540, wrist_angle 0.600
#   with a 0.3 s servo ramp (accel_time_s=0.3): singularity 0.2313 rad, smallest limit clearance 0.0573 rad
#   end pose: [-0.0000, -1.8800, 1.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.378 m above base_link
name: figure_eight
description: >-
  Raise the arm, trace three figure eights with the gripper (waist sways, shoulder, elbow and wrist
  at twice the rate, the elbow within 0.19 rad of the straight-arm singularity), and return to the start.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: rise          # by [0, +1.58, -2.34, -0.2] rad: to R = [0, -0.3, -0.84, 0.6] from the sleep pose
    duration: 4.0
    velocity: [0, "1.58/4*(1 - cos(pi*s/2))", "-2.34/4*(1 - cos(pi*s/2))", "-0.2/4*(1 - cos(pi*s/2))"]
  - name: hold
    duration: 0.5
    velocity: [0, 0, 0, 0]
  - name: enter
    duration: 2.0
    velocity:
      waist: "0.6*cos(pi*s**2/8) * pi*s/4"
      shoulder: "-0.3*cos(pi*s**2/4) * pi*s/4"
      elbow: "0.4*cos(pi*s**2/4) * pi*s/4"
      wrist_angle: "0.6*cos(pi*s**2/4) * pi*s/4"
  - name: loops
    duration: 10.0
    velocity:
      waist: "0.6*cos(pi/2*(1 + s)) * pi/2"
      shoulder: "-0.3*cos(pi*(1 + s)) * pi/2"
      elbow: "0.4*cos(pi*(1 + s)) * pi/2"
      wrist_angle: "0.6*cos(pi*(1 + s)) * pi/2"
  - name: exit
    duration: 2.0
    velocity:
      waist: "0.6*cos(11*pi/2 + pi/2*(s - s**2/4)) * pi/2*(1 - s/2)"
      shoulder: "-0.3*cos(11*pi + pi*(s - s**2/4)) * pi/2*(1 - s/2)"
      elbow: "0.4*cos(11*pi + pi*(s - s**2/4)) * pi/2*(1 - s/2)"
      wrist_angle: "0.6*cos(11*pi + pi*(s - s**2/4)) * pi/2*(1 - s/2)"
  - name: hold_again
    duration: 0.5
    velocity: [0, 0, 0, 0]
  - name: home          # the rise in reverse
    duration: 4.0
    velocity: [0, "-1.58/4*(1 - cos(pi*s/2))", "2.34/4*(1 - cos(pi*s/2))", "0.2/4*(1 - cos(pi*s/2))"]
