# The 4R planar arm of seed Ex. 3 (l = 0.5 m, |qdot| <= (4, 2, 1, 1) rad/s) tracks a fast straight
# line with its end effector: 1.3 m in 0.4 s (about 3.2 m/s), then holds the end point for 0.4 s.
# The pseudoinverse needs more than the bounds allow: it leaves the box (the guard clips it and
# the tracking error grows); SNS and HQP saturate joints and, when that is not enough, scale the
# task while keeping its direction.
kind: trajectory
description: 4R planar arm, fast straight line that forces joint-velocity saturation
duration: 1.2                  # s
dt: 0.01                       # s (100 Hz)
config:
  name: line_4r
  robot:
    name: planar_4r
    dh:
      - {alpha: 0, a: 0.5, d: 0}
      - {alpha: 0, a: 0.5, d: 0}
      - {alpha: 0, a: 0.5, d: 0}
      - {alpha: 0, a: 0.5, d: 0}
  control: {dt: 0.01}
  limits:
    velocity: [4, 2, 1, 1]     # rad/s
  stack:
    - name: ee
      tasks:
        - type: point
          name: ee
          frame: ee
          axes: [x, y]
          gain: 5.0            # 1/s, feedback on the position error
  method: hqp
  q0: [-0.3, 0.9, 0.9, 0.6]    # rad; the end effector at (0.6733, 1.0649) m
path:
  task: ee
  type: line
  start: [0.6732816, 1.0649133, 0.0]   # m, world
  end: [-0.6, 1.3, 0.0]                # m
  travel_time: 0.4                     # s
  fields: {position: position, velocity: velocity}
methods:
  - pinv
  - sns
  - name: sns
    label: sns_optimal
    options: {optimal: true}
  - name: hqp
    label: hqp_scaling
    options: {scaling: true}
  - reduced_gradient
