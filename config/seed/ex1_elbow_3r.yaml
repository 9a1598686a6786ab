# Seed exam (Robotics 2, 29 Mar 2017), Exercises 1-2: the elbow-type 3R spatial robot with link
# dynamics, and the weighted pseudoinverse J_W^# = W^-1 J^T (J W^-1 J^T)^-1 with W = B(q), the
# joint-space inertia (the kinetic-energy-minimising inverse). Symbolic parameters of the exam
# (L1..L3, m_i, A, C, D, E, F, I_i) are given numbers here.
#   DH: alpha = (pi/2, 0, 0), a = (0, L2, L3), d = (L1, 0, 0)
#   com: 1r_c1 = (A, -F, 0), 2r_c2 = (-C, 0, 0), 3r_c3 = (-D, 0, E) in the link frames
name: ex1_elbow_3r
description: elbow 3R with masses, inertia-weighted pseudoinverse (seed Ex. 1 and 2)
robot:
  name: elbow_3r
  dh:
    - alpha: "pi/2"
      a: 0
      d: 0.5                             # L1 [m]
      mass: 8.0                          # kg
      com: [0.05, -0.2, 0]               # (A, -F, 0) [m], link-1 frame
      inertia: [0.10, 0.08, 0.12]        # diagonal (Ixx, Iyy, Izz) at the com [kg m^2]
    - alpha: 0
      a: 0.4                             # L2
      d: 0
      mass: 5.0
      com: [-0.2, 0, 0]                  # (-C, 0, 0)
      inertia: [0.01, 0.07, 0.07]
    - alpha: 0
      a: 0.3                             # L3
      d: 0
      mass: 3.0
      com: [-0.15, 0, 0.03]              # (-D, 0, E)
      inertia: [0.005, 0.03, 0.03]
control:
  rate_hz: 100
stack:
  - name: ee_velocity
    tasks:
      - type: frame
        name: ee
        axes: [x, z]                     # 2 rows for 3 joints: redundant
        gain: 0
        twist: [0.2, -0.1]               # m/s
method:
  name: pinv
  options:
    weights: inertia                     # W = B(q), evaluated every cycle
  fallback: [hqp, zero]
q0: [0.3, 0.6, -0.9]
