# redctl demo --obstacle: the default demo's circle (center (0.5, 0.1, 0.15) m, radius 0.25 m,
# period 5 s, after a 1.5 s approach) with a sphere of 6 cm radius sitting on it, at its
# quarter point (0.5, 0.35, 0.15) m. Level 1: collision avoidance (the sphere; d_s = 3 cm),
# level 2: hand position, level 3: hand pointing down; objective: mid-range. The hand leaves
# the circle to pass the sphere and comes back to it; distance.png shows the smallest distance
# over time against d_s. Only hqp takes the collision level (fallback: zero).
name: demo_panda_obstacle
description: Panda hand tracking a circle with a sphere on it (collision level, HQP, 500 Hz)
robot:
  model: panda
  ee_frame: panda_hand_tcp
control:
  rate_hz: 500
limits:
  acceleration: 10.0                     # rad/s^2, every joint
obstacles:
  - {name: ball, shape: sphere, radius: 0.06, position: [0.5, 0.35, 0.15]}
stack:
  - name: safety
    tasks:
      - type: collision
        name: avoid
        obstacles: [ball]
        self: false
        safety_distance: 0.03            # m
        influence_distance: 0.15         # m
        damping_speed: 0.5               # m/s
  - name: hand_position
    tasks:
      - type: frame
        name: hand
        frame: panda_hand_tcp
        axes: [x, y, z]
        gain: 10.0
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
  fallback: [zero]
q0: [0, "-pi/4", 0, "-3*pi/4", 0, "pi/2", "pi/4"]
node:
  namespace: redctl/demo_obstacle
  state_timeout: 0.1
  target_timeout: 0.5
  listen: [tcp/127.0.0.1:7447]
  wire: zenoh-ext
