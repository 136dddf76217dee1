#!/usr/bin/env bash
# The real-robot configuration end to end, in sim: what a WidowX owner runs, with widowx_sim standing in for the
# arm and the scripted policy for the person. No object poses anywhere the policy looks: it reads the camera (48x48)
# and the arm's state, and its rewards are end-of-episode labels.
#   1. image prior data, reset-free (ariel-collect, the scripted policy, camera frames),
#   2. demos of the new task recorded with the stock lerobot-record on widowx_sim, driven by ariel_scripted, one
#      episode per call, each labelled success/failure at its end (--teleop.labels_path: the sim's stand-in for the
#      person's button),
#   3. ariel-dataset label-rewards (the labels become next.reward / next.done, and s' gets its own columns as in
#      the prior data) and merge with the prior data (--drop_unshared=true drops observation.environment_state:
#      a robot has no object poses),
#   4. lerobot-train --policy.type=ariel on the merge: the CNN on images and the arm's state, s' read from columns,
#   5. ariel-finetune --robot.type=widowx_sim --reward.source=person_in_sim: the arm's loop, rewards only from the
#      label at each trial's end, a person's reset every ROBOT_RESET_EVERY trials and never in between,
#      then its before/after table (both controllers as deployed, evaluated on a second widowx_sim).
# Everything lands in outputs/robot_in_sim/ (removed first; ROBOT_OUT moves it). Set ROBOT_* to scale it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/setup.sh
export HF_HUB_OFFLINE=1

OUT=${ROBOT_OUT:-outputs/robot_in_sim}
PRIOR_TASKS=${ROBOT_PRIOR_TASKS:-train} # the prior data's forward tasks (train: the 8 training pairs, both directions)
TRAJ=${ROBOT_TRAJECTORIES:-40}       # prior trajectories per training task (16 tasks, 30 steps each)
DEMOS=${ROBOT_DEMOS:-5}              # demos of the target, one lerobot-record call each
DEMO_S=${ROBOT_DEMO_S:-4}            # seconds per demo at 24 fps
STEPS=${ROBOT_TRAIN_STEPS:-1500}     # lerobot-train steps
BATCH=${ROBOT_BATCH:-64}
TRIALS=${ROBOT_TRIALS:-100}          # online trials of 40 steps
RESET_EVERY=${ROBOT_RESET_EVERY:-20} # a person's reset every N trials
EPISODES=${ROBOT_EVAL_EPISODES:-20}  # evaluation episodes per direction, before and after
TARGET=${ROBOT_TARGET:-duck_in_box}  # a held-out pair: the prior data never puts the duck in the box
rm -rf "$OUT"
mkdir -p "$OUT"
start=$(date +%s)
stage() { echo "== $1 ($(( ($(date +%s) - start) / 60 )) min in)"; }

stage "1/5 image prior data: ariel-collect ($TRAJ trajectories per task, 48x48 camera)"
.venv/bin/ariel-collect --dataset.root="$OUT/prior" --dataset.repo_id=local/robot_prior --tasks="$PRIOR_TASKS" \
  --trajectories_per_task="$TRAJ" \
  --with_images=true --image_size=48 --next_observations=true --noise=0.1 --workers=2 | tail -n 3

stage "2/5 $DEMOS demos of $TARGET: lerobot-record --robot.type=widowx_sim --teleop.type=ariel_scripted"
description=$(.venv/bin/python -c "from lerobot_ariel.tasks import load_registry; print(load_registry().get('$TARGET').description)")
for i in $(seq 0 $((DEMOS - 1))); do
  resume=false
  [ "$i" -gt 0 ] && resume=true
  .venv/bin/lerobot-record --robot.type=widowx_sim --robot.task="$TARGET" --robot.reset_after_success_s=0 \
    --teleop.type=ariel_scripted --teleop.seed="$i" --teleop.labels_path="$OUT/labels.txt" \
    --dataset.repo_id=local/robot_demos_raw --dataset.root="$OUT/demos_raw" --dataset.single_task="$description" \
    --dataset.num_episodes=1 --dataset.episode_time_s="$DEMO_S" --dataset.reset_time_s=0 --dataset.fps=24 \
    --dataset.video=false --dataset.push_to_hub=false --play_sounds=false --display_data=false --resume="$resume" \
    > "$OUT/record.log" 2>&1 || { tail -n 20 "$OUT/record.log"; exit 1; }
done
echo "labels (episode, success): $(grep -v '^#' "$OUT/labels.txt" | tr '\n' ' ')"

stage "3/5 label-rewards, merge with the prior data"
.venv/bin/ariel-dataset label-rewards --dataset.root="$OUT/demos_raw" --labels="$OUT/labels.txt" --output.root="$OUT/demos" \
  --next_observations=true
.venv/bin/ariel-dataset merge --dataset.roots="[$OUT/prior,$OUT/demos]" --output.root="$OUT/prior_demos" \
  --drop_unshared=true

stage "4/5 offline phase: lerobot-train --policy.type=ariel, images + arm state ($STEPS steps at batch $BATCH)"
.venv/bin/lerobot-train --policy.type=ariel --policy.encoder=cnn --policy.use_robot_state=true --policy.crop_pad=4 \
  --policy.next_observations=columns --policy.device=cpu --policy.push_to_hub=false \
  --dataset.repo_id=local/robot_prior_demos --dataset.root="$OUT/prior_demos" --output_dir="$OUT/offline" --steps="$STEPS" --batch_size="$BATCH" \
  --save_freq="$STEPS" --log_freq=100 --num_workers=2 --wandb.enable=false \
  > "$OUT/train.log" 2>&1 || { tail -n 20 "$OUT/train.log"; exit 1; }
POLICY="$OUT/offline/checkpoints/last/pretrained_model"
.venv/bin/python -c "import json,sys; f=json.load(open(sys.argv[1]))['input_features']; print('policy inputs:', ', '.join(f))" \
  "$POLICY/config.json"

stage "5/5 online phase on widowx_sim: end-of-trial labels, a person's reset every $RESET_EVERY trials ($TRIALS trials)"
.venv/bin/ariel-finetune --policy.path="$POLICY" --task="$TARGET" --robot.type=widowx_sim \
  --reward.source=person_in_sim --prior.root="$OUT/prior_demos" --demos.root="$OUT/demos" \
  --output_dir="$OUT/finetune" --total_trials="$TRIALS" --external_reset_every="$RESET_EVERY" \
  --warmup_trajectories=10 --updates_per_trajectory=10 --batch_size=64 --eval_every="$TRIALS" \
  --eval_episodes="$EPISODES"

echo "done in $(( ($(date +%s) - start) / 60 )) min; plots: $OUT/finetune/success.png, $OUT/finetune/interventions.png"
