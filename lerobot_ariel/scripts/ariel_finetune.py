"""``ariel-finetune``: ARIEL's autonomous online fine-tuning (Algorithm 1) of an offline ariel policy.

    ariel-finetune --policy.path=outputs/train/ariel/checkpoints/last/pretrained_model \\
        --env.type=ariel_widowx --env.task=mug_in_pot --prior.root=data/prior \\
        --output_dir=outputs/finetune/mug_in_pot

On a robot (the same loop through LeRobot's ``Robot`` interface; the reward is the person's y/n label at the
end of each trial on a real arm, the scene's success test on widowx_sim):

    ariel-finetune --policy.path=... --task=mug_in_pot --robot.type=widowx --robot.port=/dev/ttyDXL \
        --prior.root=data/prior --output_dir=outputs/finetune/arm --external_reset_every=25 --eval_episodes=0

Kill it at any time; the same command with ``--resume=true`` goes on where it stopped (given from the
start, a supervisor can rerun one command whatever happened). On a robot, Ctrl-C or SIGTERM finishes the
bounded step, parks the arm and switches its torque off before the run stops; a second Ctrl-C is the
emergency stop (torque off where the arm is).
"""

import logging
import sys
from contextlib import nullcontext

from lerobot.configs import parser

from ..online.config import FinetuneConfig


@parser.wrap()
def finetune(cfg: FinetuneConfig):
    from ..errors import ArielError
    from ..graceful_stop import EmergencyStop, GracefulStop

    policy_path = parser.get_path_arg("policy")
    if policy_path:
        cfg.load_policy(policy_path, parser.get_cli_overrides("policy"))
    # on a robot a Ctrl-C waits for the step's end (graceful_stop); in the gym env it stops at once
    with GracefulStop() if cfg.robot is not None else nullcontext():
        try:
            runner = _run(cfg)
        except ArielError as e:
            sys.exit(f"ariel-finetune: error: {e}")
        except KeyboardInterrupt as e:
            where = "the arm is parked, torque off; " if cfg.robot is not None else ""
            if isinstance(e, EmergencyStop):
                where = "emergency stop: torque off where the arm was; "
            sys.stderr.write(f"ariel-finetune: stopped ({where}go on with --resume=true)\n")
            sys.exit(130)
    s = runner.summary()
    n = cfg.eval_episodes
    print(f"\n| {n} episodes per direction, ± standard error | forward (target) | backward (reset) |\n|---|---:|---:|")
    for when in ("eval_before", "eval_after"):
        row = s[when]
        cells = [_rate(row.get(f"{d}_success"), n) for d in ("forward", "backward")]
        print(f"| {when.replace('eval_', '')} | {cells[0]} | {cells[1]} |")
    print(f"\n{s['trials']} trials, {s['interventions']} interventions, {s['updates']} updates, "
          f"{s['wall_s'] / 60:.1f} min; final policy: {cfg.output_dir}/final/pretrained_model")  # fmt: skip


def _run(cfg: FinetuneConfig):
    from ..errors import ArielError
    from ..online.finetune import Finetuner

    try:
        runner = Finetuner(cfg)
    except FileExistsError as e:
        raise ArielError(str(e)) from None
    try:
        runner.run()
    finally:
        runner.close()  # whatever ended the run (Ctrl-C included): a robot parks, then its torque goes off
    return runner


def _rate(p: float | None, n: int) -> str:
    """A success rate with its binomial standard error over ``n`` episodes."""
    if p is None or not n:
        return "-"
    return f"{p:.2f} ± {(p * (1 - p) / n) ** 0.5:.2f}"


def main():
    logging.basicConfig(level=logging.WARNING)
    # LeRobot warns about a missing video decoder each time a dataset is opened; online data has no video
    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
    import datasets

    import lerobot_ariel  # noqa: F401 - registers the env and policy types with draccus

    datasets.disable_progress_bars()  # one progress bar: ours

    finetune()


if __name__ == "__main__":
    main()
