# Seed exam Ex. 4: 3R planar arm (l = 1 m) at q0 = (pi/2, pi/3, -2 pi/3); primary task
# end-effector velocity v = (1, -sqrt 3) m/s, objective H = sin^2 q2 + sin^2 q3, auxiliary task:
# the endpoint of link 2 stays on the circle x^2 + (y - 1.5)^2 = 0.75.
#   reduced_gradient (primary level + H only, minor (q1, q3)): (-0.4330, 0.8660, -2.0000);
#   augmented (J_e square, ranks (2, 1, 3): no algorithmic singularity): (0, 0, -2);
#   task priority and HQP meet both levels exactly, so they give (0, 0, -2) as well.
kind: oneshot
description: seed Ex. 4, 3R planar arm, reduced gradient vs task augmentation
config: ../seed/ex4_3r.yaml
repeat: 50
tolerance: 1.0e-4
methods:
  - name: reduced_gradient
    expected: {qdot: [-0.4330, 0.8660, -2.0]}
  - name: augmented
    expected: {qdot: [0.0, 0.0, -2.0], status: ok}
  - name: hqp
    expected: {qdot: [0.0, 0.0, -2.0]}
  - name: task_priority
    expected: {qdot: [0.0, 0.0, -2.0]}
