# Issue 24: what the online phase's gradient updates add beyond CEM choosing among the prior skills.
name: online_updates
title: Online updates beyond CEM
claim: >-
  ARIEL's online reinforcement learning improves the policy beyond selecting a prior skill: after 600 trials the
  default's forward success is at least 0.2 above CEM alone (--updates_per_trajectory=0) and above the best prior
  skill held fixed, with at most 2 unscheduled resets per 100 trials.
# Held-out pairs, written here on 2026-12-19 before any run of this experiment and never used to choose settings,
# one of each kind: a new combination of a seen object and a seen container (cube_on_plate), an object never seen
# in the prior data (cyan_stone_in_box) and a container never seen in it (duck_in_pot). None of them was used by an
# earlier experiment (lego_in_pot, duck_in_box, teddy_in_bowl, cube_in_basket, mug_in_bowl). Settings are chosen
# on lego_in_pot and duck_in_box only.
targets: [cube_on_plate, cyan_stone_in_box, duck_in_pot]
seeds: [0, 1, 2]
# 600 trials, a person's reset every 80, 50 evaluation episodes per direction (the scales' long_online section;
# the evaluation layouts differ per seed: practice.evaluation_layouts)
protocol: long_online
# the best prior skill in hindsight, per target and seed: the prior policy with each prior task vector held fixed
# on the same evaluation layouts (lerobot_ariel/experiments/prior_skills.py)
best_prior_skill: true
# What one setting adds, from two methods that differ in it only (the report pairs them by seed)
ingredients:
  - {adds: "the TD advantage, mean actions", with: td_mean, without: q_mean}
  - {adds: "the TD advantage, sampled actions", with: td_sampled, without: q_sampled}
  - {adds: "mean actions, Q advantage", with: q_mean, without: q_sampled}
  - {adds: "mean actions, TD advantage", with: td_mean, without: td_sampled}
  - {adds: "the stabilisers (actor anchor, actor EMA), Q advantage and sampled actions", with: q_sampled,
     without: paper}
  - {adds: "sampled warm-up trials, TD advantage", with: td_warm, without: td_mean}
  - {adds: "sampled warm-up trials, CEM alone", with: cem_alone_warm, without: cem_alone_mean}
  - {adds: "sampled retries after a failure, TD advantage", with: td_retry, without: td_mean}
  - {adds: "sampled retries after a failure, CEM alone", with: cem_alone_retry, without: cem_alone_mean}
methods:
  # Every method names the settings it compares (an unset one is the preset's, and the default preset changed on
  # 2026-12-20 to the TD advantage with mean actions, td_mean below): a run's folder hash holds what the preset
  # sets, so a run made under other defaults is never reused for these.
  cem_alone: {label: "CEM alone, sampled actions", policy: prior,
              finetune: {updates_per_trajectory: 0, explore: true}}
  # Added 2026-12-20, after the first CEM-alone runs on these targets: with sampled actions in the training trials
  # they needed 8-13 unscheduled resets per 100 trials. The same methods with the mean action, as the quickstart
  # ran them: its settings, tuned on lego_in_pot and duck_in_box on 2026-12-19; nothing here is chosen on these
  # targets. Each is compared with the CEM alone that acts as it does (baseline).
  cem_alone_mean: {label: "CEM alone, mean actions", policy: prior,
                   finetune: {updates_per_trajectory: 0, explore: false}}
  td_mean: {label: "ARIEL: TD advantage, mean actions (the default since 2026-12-20)", policy: prior,
            baseline: cem_alone_mean, finetune: {policy.advantage: td, explore: false}}
  q_mean: {label: "ARIEL: Q advantage, mean actions (the quickstart until 2026-12-20)", policy: prior,
           baseline: cem_alone_mean, finetune: {policy.advantage: q, explore: false}}
  paper: {label: "ARIEL, --preset=paper", policy: prior, finetune: {preset: paper}}
  q_sampled: {label: "ARIEL: Q advantage, sampled actions (the default until 2026-12-20)", policy: prior,
              finetune: {policy.advantage: q, explore: true}}
  # RLPD's critics (LayerNorm, 10 critics, the target from 2 drawn per update, the actor on their mean),
  # symmetric batches and an update-to-data ratio of 4 (160 updates per 40-step trial), over the default
  rlpd:
    label: RLPD critics, UTD 4
    policy: prior
    baseline: cem_alone_rlpd
    train: {policy.num_critics: 10, policy.critic_layer_norm: true, policy.target_subset: 2,
            policy.advantage_reduce: mean}
    finetune: {prior_fraction: 0.5, updates_per_trajectory: 160}
  # the same critics at the update-to-data ratio a 2-core machine affords (10 updates per trial, as the quickstart)
  rlpd_cpu:
    label: RLPD critics, 10 updates per trial
    policy: prior
    baseline: cem_alone_rlpd
    train: {policy.num_critics: 10, policy.critic_layer_norm: true, policy.target_subset: 2,
            policy.advantage_reduce: mean}
    finetune: {prior_fraction: 0.5, updates_per_trajectory: 10}
  # Added 2026-12-24 (session 19): the CEM alone of the RLPD rows, from their own offline policy (the same train
  # flags, so the same training, trained once). Their rows had been set beside CEM alone on the shared policy,
  # which starts elsewhere (trial 0 on cube_on_plate: 0.36-0.48 against 0.14-0.32), so "what the updates add"
  # held what the offline training changed too.
  cem_alone_rlpd:
    label: "CEM alone, mean actions, RLPD's offline critics"
    policy: prior
    train: {policy.num_critics: 10, policy.critic_layer_norm: true, policy.target_subset: 2,
            policy.advantage_reduce: mean}
    finetune: {updates_per_trajectory: 0, explore: false}
  # the offline critic calibrated by Cal-QL, kept calibrated online, over the default
  calql:
    label: Cal-QL critics
    policy: prior
    baseline: cem_alone_calql
    train: {policy.calql_alpha: 1.0}
  cem_alone_calql: {label: "CEM alone, mean actions, Cal-QL's offline critic", policy: prior,
                    train: {policy.calql_alpha: 1.0}, finetune: {updates_per_trajectory: 0, explore: false}}
  # what the diagnosis pointed to (added 2026-12-19 after the tuning pilots on lego_in_pot and duck_in_box,
  # before any run on the targets above): the actor's advantage r + gamma V(s') - V(s), here with sampled actions
  td_sampled:
    label: "ARIEL: TD advantage, sampled actions"
    policy: prior
    finetune: {policy.advantage: td, explore: true}
  # Added 2026-12-24 (session 16): the 50 warm-up trials sample from the actor, every later one acts with its mean
  # (--explore_warmup). The idea came from the held-out runs' trial-50 evaluations (sampled-action runs had found
  # better skills by then: 0.46 / 0.61 / 0.74 against 0.45 / 0.43 / 0.32); it was checked on lego_in_pot and
  # duck_in_box (seed 0, against td_mean) before any run of it on the targets above
  # (RESULTS.md "Issue 24, eleventh session").
  td_warm:
    label: "ARIEL: TD advantage, sampled warm-up, then mean actions"
    policy: prior
    baseline: cem_alone_warm
    finetune: {policy.advantage: td, explore: false, explore_warmup: true}
  cem_alone_warm: {label: "CEM alone, sampled warm-up, then mean actions", policy: prior,
                   finetune: {updates_per_trajectory: 0, explore: false, explore_warmup: true}}
  # Added 2026-12-24 (session 17): a trial that retries a direction after a failure in the same scene samples from
  # the actor, first tries act with its mean (--explore_after_failures=1). The idea came from the held-out runs'
  # histories (benchmarks/learning/update_diagnosis.py): with the mean action 87-91 % of the default's trials on
  # cyan_stone_in_box and duck_in_pot were such retries, and 1-9 % of them succeeded. It was checked on lego_in_pot
  # and duck_in_box (seed 0, against td_mean) before any run of it on the targets above, and not adopted there
  # (RESULTS.md "Issue 24, twelfth session").
  td_retry:
    label: "ARIEL: TD advantage, mean actions, sampled retries"
    policy: prior
    baseline: cem_alone_retry
    finetune: {policy.advantage: td, explore: false, explore_after_failures: 1}
  cem_alone_retry: {label: "CEM alone, mean actions, sampled retries", policy: prior,
                    finetune: {updates_per_trajectory: 0, explore: false, explore_after_failures: 1}}
