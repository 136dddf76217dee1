# The appendix "Backward Controller Performance" (Table "actual-backward-controller").
name: backward_controller
title: Backward (reset) controller over training
claim: >-
  The backward controller's success improves throughout online training, like the forward controller's.
kind: backward
targets: [teddy_in_bowl, cube_in_basket]
seeds: [0, 1, 2]
methods:
  ariel: {label: ARIEL, policy: prior}
