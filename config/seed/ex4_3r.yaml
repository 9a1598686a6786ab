# Seed exam (Robotics 2, 29 Mar 2017), Exercise 4: 3R planar arm, l = 1 m, q0 = (pi/2, pi/3, -2pi/3).
# Primary: end-effector velocity v = (1, -sqrt(3)) m/s. Objective H = sin^2 q2 + sin^2 q3.
# Auxiliary (level 2): keep the endpoint of link 2 on the circle x^2 + (y - 1.5)^2 = 0.75.
#   reduced_gradient (primary level + H only): (-0.4330, 0.8660, -2.0000), minor (q1, q3)
#   augmented (both levels stacked): (0, 0, -2), ranks (2, 1, 3): no algorithmic singularity
#   hqp (both levels, strict priority): (0, 0, -2)
name: ex4_3r
description: 3R planar, reduced gradient vs task augmentation (seed Ex. 4)
robot:
  name: planar_3r
  dh:
    - {alpha: 0, a: 1, d: 0}
    - {alpha: 0, a: 1, d: 0}
    - {alpha: 0, a: 1, d: 0}
control:
  rate_hz: 100
stack:
  - name: primary
    tasks:
      - type: frame
        name: ee
        axes: [x, y]
        gain: 0
        twist: [1, "-sqrt(3)"]           # m/s; number expressions are accepted as strings
  - name: auxiliary
    tasks:
      - type: implicit
        name: circle
        shape: circle
        planar: true                     # one row (2 x2, 2 (y2 - 1.5), 0) J_p2
        frame: link2                     # DH frame 2: its origin is the endpoint of link 2
        center: [0, 1.5, 0]
        radius_squared: 0.75
        normal: [0, 0, 1]
        gain: 1
objectives:
  - type: trig_sum
    name: H
    terms:
      - {joint: 2, fn: sin2}
      - {joint: 3, fn: sin2}
method:
  name: reduced_gradient                 # takes the primary level and the objective only
  fallback: [hqp, zero]
q0: ["pi/2", "pi/3", "-2*pi/3"]
