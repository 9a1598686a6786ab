# Seed exam (Robotics 2, 29 Mar 2017), Exercise 3: 4R planar arm, l = 0.5 m, stretched along x0
# (q = 0). End-effector linear velocity v = (0, 10) m/s under |qdot_i| <= V = (4, 2, 1, 1) rad/s.
#   pinv: (2.6667, 2, 1.3333, 0.6667), box_violated (qdot_3 > V_3)
#   sns : (2.8235, 2, 1, 0.7059), the task met unscaled, min norm 3.6702
name: ex3_4r
description: 4R planar, SNS under joint velocity bounds (seed Ex. 3)
robot:
  name: planar_4r
  dh:                                    # standard DH: A_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
    - {alpha: 0, a: 0.5, d: 0}
    - {alpha: 0, a: 0.5, d: 0}
    - {alpha: 0, a: 0.5, d: 0}
    - {alpha: 0, a: 0.5, d: 0}
control:
  rate_hz: 100
limits:
  velocity: [4, 2, 1, 1]                 # rad/s
stack:
  - name: ee_velocity
    tasks:
      - type: frame
        name: ee
        frame: ee
        axes: [x, y]                     # planar linear velocity, world axes
        gain: 0                          # pure velocity task: J qdot = twist
        twist: [0, 10]                   # m/s
method:
  name: sns
  fallback: [zero]
q0: [0, 0, 0, 0]
