# Issue 25: the configuration a real WidowX needs, run in sim: the policy sees the 48x48 camera and the arm's
# state (no object poses), and online it gets only what a person at the arm gives, a success label at each
# trial's end and a reset every N trials (--robot.type=widowx_sim --reward.source=person_in_sim).
name: robot_configuration
title: The arm's own configuration (camera and arm state, end-of-trial labels) in sim
claim: >-
  ARIEL learns from the inputs and rewards a real arm has: a policy on the camera and the arm's state, fine-tuned
  online on widowx_sim with a person's end-of-trial label as its only reward, improves on a held-out target beside
  CEM alone, as the state-and-poses configuration with a reward at every step does.
# Picked on 2026-12-22, before any run of this experiment: purple_shell_in_tray, the one held-out pair no
# experiment has used (an object never seen in the prior data), and cube_on_plate (a new combination of a seen
# object and a seen container), a held-out target of issue 24's online_updates that no setting was chosen on.
targets: [purple_shell_in_tray, cube_on_plate]
seeds: [0, 1]
# 200 trials at cpu scale (600 at gpu), a person's reset every 20, 50 evaluation episodes per direction
protocol: robot_online
best_prior_skill: true  # of the prior policy: at --scale=cpu the state-and-poses one
methods:
  # the arm's configuration: the image prior data, the CNN on the camera and the arm's state, widowx_sim with the
  # person's stand-in; CNN updates at batch 64 (a 2-core machine's; 10 per trial as the state runs)
  robot_images:
    label: "camera + arm state, end-of-trial labels, widowx_sim (ARIEL)"
    policy: prior
    data: image_prior
    train: image_train
    baseline: robot_images_cem_alone
    finetune: {robot.type: widowx_sim, reward.source: person_in_sim, batch_size: 64}
  robot_images_cem_alone:
    label: "camera + arm state, end-of-trial labels, widowx_sim: CEM alone"
    policy: prior
    data: image_prior
    train: image_train
    finetune: {robot.type: widowx_sim, reward.source: person_in_sim, batch_size: 64, updates_per_trajectory: 0}
  # the configuration of every earlier learning figure: the arm's state and the objects' poses, the sim's reward
  # at every step, the gym env (state_train: the scale's state recipe; at --scale=cpu the prior policy itself)
  state_poses:
    label: "arm state + object poses, a reward every step, gym env (ARIEL)"
    policy: prior
    train: state_train
    baseline: state_poses_cem_alone
  state_poses_cem_alone:  # (not cem_alone: online_updates' method of that name samples its actions)
    label: "arm state + object poses: CEM alone"
    policy: prior
    train: state_train
    finetune: {updates_per_trajectory: 0}
