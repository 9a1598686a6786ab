# Franka Emika Panda (example-robot-data URDF, fingers locked: 7 DoF), 1 kHz.
# Level 1: hand pose (6 rows, frame task on the TCP). Level 2: elbow lateral position (1 row, world y, point task on
# panda_link4): it fixes the one-dimensional self-motion. Objective: stay mid-range.
# Joint position / velocity limits come from the URDF; accelerations are set here.
name: panda
description: Panda hand pose + elbow lateral position, strict-priority HQP
robot:
  model: panda                           # fingers panda_finger_joint1/2 are locked by default
  ee_frame: panda_hand_tcp
control:
  rate_hz: 1000
limits:
  acceleration: 10.0                     # rad/s^2, every joint
stack:
  - name: hand
    tasks:
      - type: frame
        name: hand
        frame: panda_hand_tcp
        axes: [x, y, z, rx, ry, rz]
        gain: 5.0                        # 1/s on the pose error (pose targets over zenoh)
  - name: elbow
    tasks:
      - type: point
        name: elbow
        frame: panda_link4
        axes: [y]
        gain: 2.0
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
targets:
  hand:
    twist: [0.05, 0.0, 0.02, 0.0, 0.0, 0.1]   # m/s and rad/s, world-aligned
node:
  namespace: redctl/panda
  state_timeout: 0.1
  target_timeout: 0.5
  listen: [tcp/127.0.0.1:7447]
  wire: zenoh-ext
