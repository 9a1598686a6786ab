# Seed exam Ex. 3: 4R planar arm (l = 0.5 m) stretched along x0 (q = 0), end-effector velocity
# v = (0, 10) m/s under |qdot_i| <= (4, 2, 1, 1) rad/s. One solve at q0 (repeated for timings).
#   pinv leaves the box: (2.6667, 2, 1.3333, 0.6667), qdot_3 exceeds V_3 = 1 by 0.3333;
#   SNS saturates joints 3 then 2: (2.8235, 2, 1, 0.7059), the task met unscaled, norm 3.6702,
#   the minimum-norm feasible solution (Opt-SNS and the HQP agree).
kind: oneshot
description: seed Ex. 3, 4R planar arm, SNS under joint-velocity bounds
config: ../seed/ex3_4r.yaml
repeat: 50
tolerance: 1.0e-4
methods:
  - name: pinv
    expected: {qdot: [2.6667, 2.0, 1.3333, 0.6667], box_violation: 0.3333, status: box_violated}
  - name: sns
    expected: {qdot: [2.8235, 2.0, 1.0, 0.7059], norm: 3.6702, scale: 1.0, box_violation: 0.0}
  - name: sns
    label: sns_optimal
    options: {optimal: true}
    expected: {qdot: [2.8235, 2.0, 1.0, 0.7059], norm: 3.6702, scale: 1.0, box_violation: 0.0}
  - name: hqp
    expected: {qdot: [2.8235, 2.0, 1.0, 0.7059], norm: 3.6702, scale: 1.0, box_violation: 0.0}
