# Franka Panda (7 DoF, fingers locked) with its base joint q1 = 2.6 rad, 0.3 rad from its upper
# limit 2.8973 rad: the hand TCP tracks a horizontal circle (radius 0.15 m, one turn in 2 s,
# about 0.47 m/s) that sweeps it 0.3 m round the base axis -- about 0.46 rad of q1 if q1 did it
# alone. Level 1: TCP position (feedforward + feedback); level 2: a posture task toward q0;
# objective: stay mid-range. Each cycle the position and acceleration limits shape the velocity
# box (Franka datasheet accelerations; the robot starts at rest), so near the limit the box
# shrinks: the methods that enforce it (SNS, HQP) use the other joints, the others leave it.
# 2 s at 100 Hz (201 cycles) keeps it short enough for the tests.
kind: trajectory
description: Panda TCP circle that drives the base joint into its limit, posture task, mid-range objective
duration: 2.0                  # s
dt: 0.01                       # s (100 Hz)
config:
  name: panda_circle
  robot:
    model: panda               # example-robot-data, fingers locked, TCP frame panda_hand_tcp
  control: {dt: 0.01}
  limits:
    acceleration: [15, 7.5, 10, 12.5, 15, 20, 20]   # rad/s^2
  stack:
    - name: tcp
      tasks:
        - type: point
          name: tcp
          axes: [x, y, z]
          gain: 5.0            # 1/s
    - name: posture
      tasks:
        - type: posture
          name: posture
          target: [2.6, 0.3, 0.0, -1.6, 0.0, 1.9, 0.785]   # rad (= q0)
          gain: 1.0            # 1/s
  objectives:
    - type: mid_range
      name: mid_range
  method: hqp
  q0: [2.6, 0.3, 0.0, -1.6, 0.0, 1.9, 0.785]   # rad; TCP at (-0.5572, 0.3352, 0.3540) m
path:
  task: tcp
  type: circle
  center: [-0.63451735, 0.20667159, 0.35403248]   # m, world: TCP + 0.15 m along increasing q1
  radius: 0.15                   # m
  period: 2.0                    # s
  phase: 0.0                     # rad: start at center + radius * u = the TCP at q0
  axes: [[0.51550137, 0.85688875, 0.0], [-0.85688875, 0.51550137, 0.0]]   # horizontal circle
methods:
  - pinv                       # both levels flattened into one least-squares system
  - task_priority
  - reduced_gradient           # TCP level + mid-range gradient only
  - sns
  - name: sns
    label: sns_optimal
    options: {optimal: true}
  - hqp
  - name: hqp
    label: hqp_scaling
    options: {scaling: true}
