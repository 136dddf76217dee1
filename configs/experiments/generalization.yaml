# Paper section 5.1 ("Generalization", Table "generalization1") and the appendix's Tray Drawer table: the
# fine-tuned forward controller on the same container with objects it never saw, at several points of training.
name: generalization
title: Zero-shot generalization to unseen objects
claim: >-
  ARIEL policies fine-tuned on a target generalise to unseen objects in the same container (54 % at the best
  epoch in the paper) far better than a policy trained only on the target task's data (12 %); earlier
  checkpoints (360 trials) generalise better than later ones (600).
kind: generalization
targets: [teddy_in_bowl, cube_in_basket]
seeds: [0, 1, 2]
objects: [mug, cyan_stone, purple_shell]   # the registry's held-out objects, swapped in for the target's
methods:
  ariel: {label: ARIEL, policy: prior}
  # trained on the paper's 512 trajectories of the target pair (scales.yaml, oracle_data: the sample-efficiency
  # oracle's data and offline policy, shared), not on the prior's 150 per task, which score 0.15 on the target
  target_only: {label: Target data only (512 trajectories per task), policy: target, data: oracle_data,
                finetune: {method: fixed_task}}
