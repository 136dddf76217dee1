"""Where ``ariel-finetune`` practises: the gym env's scene (``--env.*``) or a LeRobot robot (``--robot.*``).

Each run has a training world and, when it evaluates, its own evaluation world, so evaluation never
disturbs the training scene: a second scene in sim, a second ``widowx_sim`` robot; on a real arm there is
only the one, so evaluation episodes run on it (each starts with the person's reset).
"""

from __future__ import annotations

from dataclasses import replace

from ..dataset_schema import FORWARD
from ..tasks import load_registry
from ..trial_envs import (
    ClassifierReward,
    HumanSuccessLabel,
    RobotTrialEnv,
    SimSuccess,
    SimTrialEnv,
    SimulatedPerson,
    TrialEnv,
    lerobot_reward_classifier,
)
from .config import FinetuneConfig, FinetuneError


def make_worlds(cfg: FinetuneConfig, obs_type: str, image_size: int) -> tuple[TrialEnv, TrialEnv | None]:
    """(training world, evaluation world or None) for ``cfg``; the policy reads ``obs_type`` observations."""
    if cfg.robot is None:
        registry = load_registry(cfg.env.registry)  # --env.registry: the user's tasks beside the bundled ones
        env = SimTrialEnv(cfg.env.task, obs_type=obs_type, image_size=image_size, seed=cfg.seed, registry=registry)
        if cfg.reward.source == "person_in_sim":
            env = SimulatedPerson(env, lambda world=env: world.env.scene.success())
        ev = None  # evaluation asks the scene itself: it measures the policy, it is not part of the practice
        if cfg.eval_episodes:
            ev = SimTrialEnv(
                cfg.env.task, obs_type=obs_type, image_size=image_size, seed=cfg.seed + 1, registry=registry
            )
        return env, ev
    if obs_type != "pixels_agent_pos":
        raise FinetuneError(
            f"this policy reads {obs_type!r} observations; a robot gives the camera image and the arm's state "
            "only (no object poses): fine-tune a policy trained on images (ariel-collect --with_images=true, "
            "the default) on a robot"
        )
    robot_image = getattr(cfg.robot, "image_size", image_size)
    if robot_image != image_size:
        raise FinetuneError(f"the policy takes {image_size} px images: pass --robot.image_size={image_size}")
    env = _robot_world(cfg, cfg.robot, cfg.seed)
    if cfg.reward.source == "person_in_sim":
        env = SimulatedPerson(env, env.robot.success)
    ev = None
    if cfg.eval_episodes:
        if cfg.robot.type == "widowx_sim":
            try:
                ev = _robot_world(cfg, replace(cfg.robot, id=f"{cfg.robot.id or 'sim'}-eval"), cfg.seed + 1)
            except BaseException:
                env.close()  # the training robot is connected already
                raise
        else:
            ev = env
    return env, ev


def _robot_world(cfg: FinetuneConfig, robot_cfg, seed: int) -> RobotTrialEnv:
    from lerobot.robots.utils import make_robot_from_config

    # --env.registry (or, given alone, --robot.registry of widowx_sim): the user's tasks beside the bundled ones
    path = cfg.env.registry or getattr(robot_cfg, "registry", None)
    registry = load_registry(path)
    task = registry.get(cfg.env.task)
    if task.direction != FORWARD:
        raise FinetuneError(f"{cfg.env.task!r} is a backward task; give its forward task {task.reverse!r} as --task")
    if robot_cfg.type == "widowx_sim":
        # the loop resets the scene itself (and counts it): the sim's own stand-ins for a person stay off
        robot_cfg = replace(robot_cfg, task=task.name, seed=seed, reset_after_success_s=0.0,
                            reset_when_unreachable=False, registry=path)  # fmt: skip
    robot = make_robot_from_config(robot_cfg)
    robot.connect()
    source = cfg.reward.source
    if source == "auto":
        source = "sim" if robot_cfg.type == "widowx_sim" else "label"
    try:
        if source in ("sim", "person_in_sim"):  # the stand-in person wraps the world (make_worlds); eval asks the sim
            reward = SimSuccess(robot)
        elif source == "classifier":
            reward = ClassifierReward(lerobot_reward_classifier(str(cfg.reward.classifier_path), cfg.device),
                                      cfg.reward.threshold)  # fmt: skip
        else:
            reward = HumanSuccessLabel()
    except BaseException:
        robot.disconnect()  # parks it; nothing else is open yet
        raise
    names = (task.name, task.reverse)
    return RobotTrialEnv(robot, *names, {n: registry.get(n).description for n in names}, reward)
