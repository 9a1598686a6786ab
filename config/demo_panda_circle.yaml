# redctl demo (default stack): the Panda hand tracks a circle whose outer part drives the elbow
# (panda_joint4) to its upper position limit and joint 3 to its velocity bound.
# The circle (redctl demo defaults; --center/--radius/--period change it):
#   center (0.5, 0.1, 0.15) m, radius 0.25 m, horizontal, period 5 s, reached from the start
#   pose by a 1.5 s smoothstep approach. Targets stream on <ns>/target/hand at ~200 Hz:
#   position (3) and its feedforward velocity twist (3).
# Level 1: hand position (3 rows). Level 2: hand pointing down (3 rows). Objective: mid-range.
name: demo_panda_circle
description: Panda hand tracking a circle near its joint limits (HQP, 500 Hz)
robot:
  model: panda                           # fingers locked: 7 DoF
  ee_frame: panda_hand_tcp
control:
  rate_hz: 500
limits:
  acceleration: 10.0                     # rad/s^2, every joint (velocity, position: URDF)
stack:
  - name: hand_position
    tasks:
      - type: frame
        name: hand
        frame: panda_hand_tcp
        axes: [x, y, z]
        gain: 10.0                       # 1/s on the position error
  - name: hand_orientation
    tasks:
      - type: frame
        name: hand_orientation
        frame: panda_hand_tcp
        axes: [rx, ry, rz]
        gain: 5.0
        target_orientation: [1.0, 0.0, 0.0, 0.0]   # x, y, z, w: pointing down
objectives:
  - type: mid_range
    name: mid_range
    weight: 0.1
method:
  name: hqp
  options:
    backend: daqp
  fallback: [sns, zero]
q0: [0, "-pi/4", 0, "-3*pi/4", 0, "pi/2", "pi/4"]
node:
  namespace: redctl/demo
  state_timeout: 0.1
  target_timeout: 0.5
  listen: [tcp/127.0.0.1:7447]
  wire: zenoh-ext
