# The settings each experiment runs at, by --scale. Every stage is a stock command line (ariel-collect,
# lerobot-train, ariel-finetune); the keys below are those commands' own flags, without the dashes.
#
# cpu:  state-based, sized so that all five experiments fit about 6 hours of a 2-core machine
#       (benchmarks/RESULTS.md has what each cut costs against the paper's settings)
# gpu:  the paper's image-based settings (48x48 camera, the paper's CNN, 600 trials, N = 80); a GPU
# toy:  seconds per job: what the tests run, to check the plumbing (its figures mean nothing)
cpu:
  prior:                  # ariel-collect: the 8 + 8 training tasks, the README's state recipe
    trajectories_per_task: 150
    with_images: false
    align_yaw: false
    next_observations: true
    noise: 0.1
    wrong_place_prob: 0.5
  target_data:            # ariel-collect on the target pair itself: the oracle's and target-data-only's data
    trajectories_per_task: 150
  oracle_data:            # over target_data for the sample-efficiency oracle_512: the paper's oracle's count
    trajectories_per_task: 512
  demos:                  # ariel-collect on the target pair: scripted "demos" until recorded ones exist
    trajectories_per_task: 40
    noise: 0.05
    wrong_place_prob: 0.0
  train:                  # lerobot-train
    config_path: recipes/offline_state_cpu.json
    steps: 3000
    save_freq: 1000       # a killed training resumes from its last checkpoint
  finetune:               # ariel-finetune
    total_trials: 300
    external_reset_every: 40
    warmup_trajectories: 50
    updates_per_trajectory: 10
    eval_every: 50
    eval_episodes: 20
  generalization:         # trial 50: the offline networks with 50 trials of z search (updates start after warm-up)
    trials: [50, 100, 200, 300]
    episodes: 20
  long_online:            # over finetune for online_updates (issue 24's protocol): 600 trials, N = 80, 50 episodes
    total_trials: 600
    external_reset_every: 80
    eval_every: 100
    eval_episodes: 50
  # robot_configuration (issue 25): the arm's own inputs, the 48x48 camera and the arm's state
  image_prior:            # over prior: the same 16 training tasks and trajectories, with camera frames (s' too)
    with_images: true
    image_size: 48
  image_train:            # over train: the paper's CNN on the camera and the arm's state, at a CPU's batch
    config_path: recipes/offline_image_cpu.json
    steps: 3000
    batch_size: 128
  state_train: {}         # over train for its state-and-poses rows: the scale's own (the state recipe)
  robot_online:           # over finetune: a person's reset every 20 trials, 50 evaluation episodes
    total_trials: 200
    external_reset_every: 20
    eval_every: 100
    eval_episodes: 50
gpu:
  prior:
    trajectories_per_task: 512
  target_data:
    trajectories_per_task: 512
  oracle_data:            # the same as target_data here: oracle_512 shares the oracle's data and policy
    trajectories_per_task: 512
  demos:
    trajectories_per_task: 40
    noise: 0.05
  train:
    config_path: recipes/offline_image_gpu.json
    steps: 100000
  finetune:
    total_trials: 600
    external_reset_every: 80
    warmup_trajectories: 100
    updates_per_trajectory: 25
    eval_every: 40
    eval_episodes: 20
    device: cuda
  generalization:         # trial 100: the offline networks with 100 trials of z search (warm-up)
    trials: [100, 360, 600]
    episodes: 20
  long_online:
    eval_every: 100
    eval_episodes: 50
  image_prior:            # the prior section is already the paper's images; s' as columns for the loader
    with_images: true
    image_size: 48
    next_observations: true
  image_train:
    config_path: recipes/offline_image_gpu.json
    policy.next_observations: columns
  state_train:            # its state-and-poses rows stay state-based here too (this scale's prior has no s' columns)
    config_path: recipes/offline_state_cpu.json
    policy.device: cuda
    policy.next_observations: delta
  robot_online:           # the paper's 600 trials; a person's reset every 20, as on the arm
    total_trials: 600
    external_reset_every: 20
    eval_every: 100
    eval_episodes: 50
toy:
  prior:
    tasks: duck_in_bowl
    trajectories_per_task: 2
    steps: 6
    with_images: false
    next_observations: true
    workers: 1
  target_data:
    trajectories_per_task: 2
    steps: 6
    with_images: false
    next_observations: true
    workers: 1
  oracle_data:
    trajectories_per_task: 3
  demos:
    trajectories_per_task: 2
    steps: 6
    with_images: false
    next_observations: true
    workers: 1
  train:
    config_path: recipes/offline_state_cpu.json
    steps: 2
    batch_size: 8
    num_workers: 0
    policy.mlp_hidden_dims: "[16,16]"
  finetune:
    total_trials: 4
    trajectory_length: 5
    external_reset_every: 3
    warmup_trajectories: 1
    updates_per_trajectory: 1
    batch_size: 8
    eval_every: 2
    eval_episodes: 1
  generalization:
    trials: [2, 4]
    episodes: 1
  long_online: {}
  image_prior:
    with_images: true
    image_size: 48
  image_train:
    config_path: recipes/offline_image_cpu.json
    steps: 2
    batch_size: 8
    num_workers: 0
  state_train: {}
  robot_online:
    external_reset_every: 2
