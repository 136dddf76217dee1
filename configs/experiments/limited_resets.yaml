# Paper section 5.2 and the appendix "Simulated Experiments", Figure "Limited Resets".
name: limited_resets
title: Limited resets
claim: >-
  With an external reset only every N trials, ARIEL learns the new task while R3L and Multi-task RL make no
  progress online; ARIEL closely matches ARIEL + resets (an external reset after every trial).
# Held-out pairs for the final comparison, picked on 2026-12-16 before any run of this sweep, by kind: a new
# combination of a seen object and a seen container (teddy_in_bowl) and a container never seen in the prior
# data (cube_in_basket). Settings were chosen on lego_in_pot and duck_in_box only.
targets: [teddy_in_bowl, cube_in_basket]
seeds: [0, 1, 2]
methods:
  ariel: {label: ARIEL, policy: prior}
  r3l: {label: R3L, policy: prior, finetune: {method: r3l}}
  multitask_rl: {label: Multi-task RL, policy: prior, finetune: {method: fixed_task}}
  ariel_resets: {label: ARIEL + resets, policy: prior, finetune: {external_reset_every: 1}}
