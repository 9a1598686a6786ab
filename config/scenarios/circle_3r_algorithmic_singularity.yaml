# The 3R planar arm of seed Ex. 4 (l = 1 m) from q0 = (pi/2, pi/3, -2 pi/3): the end effector
# tracks a straight line (primary level) while the endpoint of link 2 stays on the circle
# x^2 + (y - 1.5)^2 = 0.75 (auxiliary level); H = sin^2 q2 + sin^2 q3 is the objective.
# With p2 on the circle the end effector can only be within r - 1 .. r + 1 (r = 0.866 m) of the
# circle's centre c = (0, 1.5): at the outer boundary link 3 points radially, and the extended
# Jacobian J_e = [J; J_a] loses rank while J and J_a keep theirs: an algorithmic singularity.
# The line runs from (0, 2) (0.5 m from c) to (-1.95, 1.5) (1.95 m from c, beyond the boundary),
# so the arm is driven onto the singularity and held against it:
#   augmented and task priority (Siciliano) ask for hundreds of rad/s near it (raw output);
#   Chiaverini's variant stays bounded, giving way on the circle;
#   the HQP keeps the end-effector level first under the box and gives way on the circle;
#   the reduced gradient (primary level + H only) tracks the line and ignores the circle.
kind: trajectory
description: 3R planar arm, line to the edge of the circle-constrained workspace (algorithmic singularity)
duration: 3.0                  # s
dt: 0.01                       # s (100 Hz)
config:
  name: circle_3r
  robot:
    name: planar_3r
    dh:
      - {alpha: 0, a: 1, d: 0}
      - {alpha: 0, a: 1, d: 0}
      - {alpha: 0, a: 1, d: 0}
  control: {dt: 0.01}
  limits:
    velocity: [3, 3, 3]        # rad/s
  stack:
    - name: primary
      tasks:
        - type: point
          name: ee
          frame: ee
          axes: [x, y]
          gain: 5.0            # 1/s
    - name: auxiliary
      tasks:
        - type: implicit
          name: circle
          shape: circle
          planar: true
          frame: link2         # the endpoint of link 2
          center: [0, 1.5, 0]
          radius_squared: 0.75
          gain: 5.0            # 1/s on f = x^2 + (y - 1.5)^2 - 0.75
  objectives:
    - type: trig_sum
      name: H
      terms:
        - {joint: 2, fn: sin2}
        - {joint: 3, fn: sin2}
  method: hqp
  q0: ["pi/2", "pi/3", "-2*pi/3"]   # end effector at (0, 2) m, p2 = (-0.866, 1.5) m on the circle
path:
  task: ee
  type: line
  start: [0.0, 2.0, 0.0]       # m
  end: [-1.95, 1.5, 0.0]       # m, 1.95 m from c, beyond the boundary r + 1 = 1.866 m
  travel_time: 2.5             # s
methods:
  - reduced_gradient
  - augmented
  - name: augmented
    label: augmented_rcond
    options: {rcond: 1.0e-3}   # singular values below 1e-3 sigma_max count as lost rank
  - hqp
  - task_priority
  - name: task_priority
    label: task_priority_chiaverini
    options: {variant: chiaverini}
