# Paper section 5.2, Figure "Sample Efficiency": resets at the end of every trial for every method.
name: sample_efficiency
title: Sample efficiency (an external reset after every trial)
claim: >-
  ARIEL adapts almost as quickly as an oracle trained offline on data of the target task itself, whereas
  AWAC from scratch (no prior data) makes no progress.
targets: [teddy_in_bowl, cube_in_basket]
seeds: [0, 1, 2]
methods:
  ariel_resets: {label: ARIEL (+ resets), policy: prior, finetune: {external_reset_every: 1}}
  oracle: {label: Oracle (target data), policy: target, finetune: {method: fixed_task, external_reset_every: 1}}
  # The oracle above has as much data per task as the prior (the paper's design, at the scale's size). The
  # paper's oracle had 512 trajectories of its task: at scale cpu 3.4x the above (scales.yaml, oracle_data).
  oracle_512:
    label: Oracle (512 target trajectories per task)
    policy: target
    data: oracle_data
    finetune: {method: fixed_task, external_reset_every: 1}
  awac_scratch:
    label: AWAC from scratch
    policy: scratch
    finetune: {method: fixed_task, from_scratch: true, external_reset_every: 1}
