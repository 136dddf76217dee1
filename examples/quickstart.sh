#!/usr/bin/env bash
# The README's main job on the embedded default (local data, the sim, CPU), end to end with the stock CLIs:
#   1. collect a small multi-task prior dataset with the noisy, sometimes-wrong scripted policy (reset-free),
#   2. train the ariel policy offline with lerobot-train (the state-based CPU recipe's 3,000 steps at a quarter
#      of its batch: about the time 1,000 full batches take, and a reset skill the online phase can use,
#      benchmarks/RESULTS.md "quickstart"),
#   3. fine-tune it online, reset-free, on a held-out task with ariel-finetune (CEM over task embeddings and the
#      default preset's updates: the TD advantage, training trials acting with the mean action; README "What the
#      updates add"),
#   4. beside it, the same online run with no gradient updates (CEM alone, run in parallel) and the offline
#      policy with each forward prior task vector held fixed (the best prior skill in hindsight), then
#   5. print the before/after table with those rows: episodic success of the target task and its reset task, 50
#      episodes per direction from fresh layouts, with binomial standard errors; what the updates added is
#      their row minus CEM alone's.
# Everything lands in outputs/quickstart/ (removed first; QUICK_OUT moves it). Set QUICK_* to scale it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash .ci/setup.sh
export HF_HUB_OFFLINE=1

OUT=${QUICK_OUT:-outputs/quickstart}
TRAJ=${QUICK_TRAJECTORIES:-150}     # per training task (16 tasks x 30 steps each): the README's state recipe
STEPS=${QUICK_TRAIN_STEPS:-3000}    # lerobot-train steps (the recipe's 3,000)
BATCH=${QUICK_BATCH:-256}           # ... at this batch (the recipe's 1,024: 15-20 min on 2 cores)
TRIALS=${QUICK_TRIALS:-300}         # online trials of 40 steps
EPISODES=${QUICK_EVAL_EPISODES:-50} # evaluation episodes per direction, before and after
TARGET=${QUICK_TARGET:-lego_in_pot} # a held-out pair: the lego brick was never put in the pot in the prior data
rm -rf "$OUT"
mkdir -p "$OUT"
start=$(date +%s)

echo "== 1/3 prior data: ariel-collect ($TRAJ trajectories per task)"
.venv/bin/ariel-collect --dataset.root="$OUT/prior" --dataset.repo_id=local/quickstart_prior \
  --trajectories_per_task="$TRAJ" --with_images=false --align_yaw=false --next_observations=true --noise=0.1 \
  --wrong_place_prob=0.5 --workers=2 | tail -n 3

echo "== 2/3 offline phase: lerobot-train --policy.type=ariel ($STEPS steps at batch $BATCH)"
.venv/bin/lerobot-train --config_path=configs/recipes/offline_state_cpu.json --dataset.repo_id=local/quickstart_prior \
  --dataset.root="$OUT/prior" --output_dir="$OUT/offline" --steps="$STEPS" --batch_size="$BATCH" --save_freq="$STEPS" --log_freq=250 \
  > "$OUT/train.log" 2>&1 || { tail -n 20 "$OUT/train.log"; exit 1; }
echo "trained: $OUT/offline/checkpoints/last/pretrained_model (log: $OUT/train.log)"

echo "== 3/3 online phase: ariel-finetune on $TARGET ($TRIALS trials, external reset every 40), and CEM alone beside it"
POLICY="$OUT/offline/checkpoints/last/pretrained_model"
online() {  # the quickstart's online settings; extra flags go on
  .venv/bin/ariel-finetune --policy.path="$POLICY" --env.type=ariel_widowx --env.task="$TARGET" \
    --prior.root="$OUT/prior" --total_trials="$TRIALS" --external_reset_every=40 --warmup_trajectories=20 \
    --updates_per_trajectory=10 --eval_every=100 --eval_episodes="$EPISODES" "$@"
}
# CEM alone (the same seed, so the same trials until the first update and the same evaluation layouts) on one core
OMP_NUM_THREADS=1 online --output_dir="$OUT/finetune_cem_alone" --updates_per_trajectory=0 > "$OUT/cem_alone.log" 2>&1 &
cem_pid=$!
trap 'kill "$cem_pid" 2>/dev/null || true' EXIT  # the main run failing must not leave CEM alone running on
online --output_dir="$OUT/finetune"
wait "$cem_pid" || { tail -n 20 "$OUT/cem_alone.log"; exit 1; }
echo "== the best prior skill: the offline policy with each prior task vector held fixed, in its own direction"
.venv/bin/python benchmarks/learning/prior_skills_on_target.py --policy "$POLICY" --prior "$OUT/prior" --task "$TARGET" \
  --episodes "$EPISODES" --vectors own --seed 0 --json "$OUT/prior_skills.json" > "$OUT/prior_skills.log" 2>&1 \
  || { tail -n 20 "$OUT/prior_skills.log"; exit 1; }
.venv/bin/python benchmarks/learning/compare_runs.py --run "$OUT/finetune" --cem_run "$OUT/finetune_cem_alone" \
  --prior_skills "$OUT/prior_skills.json"

echo "done in $(( ($(date +%s) - start) / 60 )) min; plots: $OUT/finetune/success.png, $OUT/finetune/interventions.png"
