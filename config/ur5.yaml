# Universal Robots UR5 (example-robot-data URDF, 6 DoF), 500 Hz.
# Level 1: tool position only (3 rows: x, y, z), so the arm is redundant by 3.
# Level 2: posture of the wrist joints (3 rows) fixes the remaining freedom.
name: ur5
description: UR5 tool position + wrist posture, strict-priority HQP
robot:
  model: ur5
  ee_frame: tool0
control:
  rate_hz: 500
limits:
  velocity: 1.5                          # rad/s, below the URDF's 3.15
  acceleration: 8.0                      # rad/s^2
stack:
  - name: tool_position
    tasks:
      - type: frame
        name: tool
        frame: tool0
        axes: [x, y, z]
        gain: 5.0
  - name: wrist_posture
    tasks:
      - type: posture
        name: wrist
        joints: [wrist_1_joint, wrist_2_joint, wrist_3_joint]
        target: ["-pi/2", "-pi/2", 0]
        gain: 1.0
method:
  name: hqp
  options:
    backend: daqp
  fallback: [sns, zero]
q0: [0, "-pi/2", "pi/2", "-pi/2", "-pi/2", 0]
targets:
  tool:
    twist: [0.05, -0.02, 0.03]           # m/s, world axes
node:
  namespace: redctl/ur5
  listen: [tcp/127.0.0.1:7448]
