# Wave hello: rise from the sleep pose, sway the waist while the shoulder nods, the elbow beckons
# and the wrist flaps, then go back to exactly where the dance started.
#
# Every velocity starts and ends each segment at zero and is continuous across segments, which suits
# the servos' acceleration ramp:
# - rise/home move each joint by D in T = 4 s with v = D/T (1 - cos(2 pi s/T)) (peak 2D/T).
# - hello lasts 6 s, a whole number of periods of every joint (waist and shoulder 3 s, elbow 1.5 s,
#   wrist 2 s); each joint moves as A (1 - cos(2 pi s/P)), i.e. v = A (2 pi/P) sin(2 pi s/P), so the
#   pose at the end of hello equals the pose at its start.
# Net displacement is zero: the dance ends where it started, so it can be repeated.
# The elbow beckons between -0.6 and -1.0 rad: it comes within 0.234 rad of the straight-arm
# singularity (elbow -1.2341 rad, where the Jacobian loses rank) but never reaches it.
#
# Predicted with xsarm_twist.core.choreography.predict_trajectory from the sleep pose
# [0, -1.88, 1.5, 0.8] rad (also where the Interbotix simulator starts), dt = 2 ms, no servo
# ramp (tests/core/test_choreography.py checks these numbers):
#   clearance [rad]   to lower limit            to upper limit
#   waist           2.6416 at t =  4.000 s     2.6416 at t =  9.000 s
#   shoulder        0.0573 at t = 15.000 s     1.7675 at t =  9.000 s
#   elbow           1.1119 at t =  9.750 s     0.1057 at t =  0.000 s
#   wrist_angle     2.0453 at t =  4.000 s     1.1468 at t =  7.500 s
#   straight-arm singularity (elbow = -1.2341 rad): closest 0.2341 rad at t = 9.750 s (hello), never crossed
#   peak |command| [rad/s]: waist 1.047, shoulder 0.840, elbow 1.050, wrist_angle 1.100 (limit 3.1415)
#   range of motion [rad]: waist 1.000, shoulder 1.980, elbow 2.500, wrist_angle 0.700
#   with a 0.3 s servo ramp (accel_time_s=0.3): singularity 0.3096 rad, smallest limit clearance 0.0573 rad
#   end pose: [0.0000, -1.8800, 1.5000, 0.8000] rad
#   gripper (ee_gripper_link) height: lowest 0.087 m, highest 0.350 m above base_link
# (The shoulder's 0.0573 rad is the sleep pose itself; the safety filter's ramp-down zone, 2 x margin,
# slows the last few mrad of the return to it.)
name: wave
description: >-
  Rise from the sleep pose, wave hello with every joint (waist sway, shoulder nod, elbow beckoning
  to within 0.23 rad of the straight-arm singularity, wrist flap) for 6 s, and return to the start.
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - name: rise          # by [-0.5, +1.68, -2.1, -0.5] rad: to [-0.5, -0.2, -0.6, 0.3] from the sleep pose
    duration: 4.0
    velocity:
      waist: "-0.5/4*(1 - cos(pi*s/2))"
      shoulder: "1.68/4*(1 - cos(pi*s/2))"
      elbow: "-2.1/4*(1 - cos(pi*s/2))"
      wrist_angle: "-0.5/4*(1 - cos(pi*s/2))"
  - name: hold
    duration: 0.5
    velocity: [0, 0, 0, 0]
  - name: hello         # waist +1.0 and back (P 3 s), shoulder +0.3 (3 s), elbow -0.4 (1.5 s), wrist +0.7 (2 s)
    duration: 6.0
    velocity:
      waist: "0.5*(2*pi/3)*sin(2*pi*s/3)"
      shoulder: "0.15*(2*pi/3)*sin(2*pi*s/3)"
      elbow: "-0.2*(2*pi/1.5)*sin(2*pi*s/1.5)"
      wrist_angle: "0.35*pi*sin(pi*s)"
  - name: hold_again
    duration: 0.5
    velocity: [0, 0, 0, 0]
  - name: home          # the rise in reverse
    duration: 4.0
    velocity:
      waist: "0.5/4*(1 - cos(pi*s/2))"
      shoulder: "-1.68/4*(1 - cos(pi*s/2))"
      elbow: "2.1/4*(1 - cos(pi*s/2))"
      wrist_angle: "0.5/4*(1 - cos(pi*s/2))"
