# Paper section 5.1, transfer with demonstrations (Table "real-world-forward", out-of-distribution rows),
# here in sim with scripted demos of the target until recorded ones exist.
name: transfer_with_demos
title: Transfer with demonstrations
claim: >-
  On an out-of-distribution task, about 40 demos added to the prior data let ARIEL learn it online
  (e.g. 4/10 -> 9/10), while fine-tuning from the demos only largely fails.
# mug_in_bowl: the mug is an object with no prior data (the registry's test split), picked before any run
targets: [mug_in_bowl]
seeds: [0, 1, 2]
methods:
  ariel_demos: {label: ARIEL (prior + demos), policy: prior_demos, finetune: {demos: true}}
  demos_only: {label: Demos only, policy: demos, finetune: {demos: true}}
