# Franka Panda (7 DoF, fingers locked): the hand TCP is driven along a straight line that runs
# through a sphere (radius 5 cm) and then down into a table top (a box, top face at z = 0.20 m),
# ending 3 cm inside it and 25 cm to the side.
# Level 1: collision avoidance (the sphere and the table, plus self collision), velocity dampers
# with d_s = 2 cm; level 2: the TCP position (line feedforward + feedback); level 3: a posture
# toward q0. The hand goes around the sphere, then slides across the table top d_s above it
# (docs/tasks.md, `collision`); only hqp takes the inequality level (daqp and quadprog compared).
# 2 s at 100 Hz (201 cycles; the damper's gain x period is 0.05).
kind: trajectory
description: Panda hand driven through a sphere and into a table; collision level first
duration: 2.0                  # s
dt: 0.01                       # s (100 Hz)
config:
  name: panda_obstacle_table
  robot:
    model: panda
  control: {dt: 0.01}
  limits:
    acceleration: [15, 7.5, 10, 12.5, 15, 20, 20]   # rad/s^2
  obstacles:
    - {name: ball, shape: sphere, radius: 0.05, position: [0.404, 0.1, 0.36]}
    - {name: table, shape: box, size: [0.6, 0.8, 0.1], position: [0.6, 0.0, 0.15]}
  stack:
    - name: safety
      tasks:
        - type: collision
          name: avoid
          obstacles: all
          self: true
          safety_distance: 0.02      # m
          influence_distance: 0.12   # m
          damping_speed: 0.5         # m/s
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
          target: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
          gain: 1.0            # 1/s
  method: {name: hqp, fallback: [zero]}
  q0: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]   # TCP at (0.3069, 0, 0.4869) m
path:
  task: tcp
  type: line
  start: [0.3068906, 0.0, 0.4868821]   # m, world: the TCP at q0
  end: [0.55, 0.25, 0.17]              # m: 3 cm inside the table top
  travel_time: 1.2                     # s
methods:
  - hqp
  - name: hqp
    label: hqp_quadprog
    options: {backend: quadprog}
