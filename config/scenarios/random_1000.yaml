# 1000 seeded random problems: one equality task J qdot = v (J m x n) under a joint-velocity box.
# m in {2, 3, 6}, n in 3..10; about 15 % rank-deficient J, 10 % v outside the range of J
# (infeasible: only s = 0 keeps the direction), the rest regular. The load factor (largest
# |pinv(J) v|_i / bound_i) is drawn log-uniformly in [0.3, 5], so some problems need no
# saturation, some need saturations, some need scaling; one box in ten is shifted by up to half
# its width per joint, so it may exclude 0 (as acceleration bounds around the previous command
# do; when not even s = 0 is feasible the LP scale is undefined and that problem is left out of
# the LP columns). Every method is compared with the
# LP-optimal scale and, when it reports scale 1, with the minimum-norm KKT certificate.
kind: random
description: 1000 seeded random single-task problems (m in {2,3,6}, n in 3..10)
count: 1000
seed: 2017
m: [2, 3, 6]
n: [3, 10]
rank_deficient: 0.15
infeasible: 0.1
load: [0.3, 5.0]
shifted_box: 0.1
chunk: 100
methods:
  - pinv
  - task_priority
  - augmented
  - reduced_gradient
  - sns
  - name: sns
    label: sns_optimal
    options: {optimal: true}
  - hqp
  - name: hqp
    label: hqp_scaling
    options: {scaling: true}
