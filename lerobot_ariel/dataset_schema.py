"""The schema every part of ARIEL agrees on: directions, feature names, state and action names, fps.

This module is the bottom of the package: the simulator, the env, the policy, the dataset tools and
the online loop import their names from here, and it imports nothing of ours.

Frame features: ``observation.images.<camera>`` (HxWx3, image or video), ``observation.state``
(16-D robot state), ``observation.environment_state`` (object and container poses), ``action``
(7-D), ``next.reward`` (0/1 after the action), ``next.done`` (True on the last frame of a
trajectory), and the task string. One trajectory is one episode. Optionally (``ariel-collect
--next_observations=true``) ``observation.next_state`` and ``observation.next_environment_state``,
the state after the action, so that state-based training reads (s, s') from one row.

``meta/ariel_tasks.json`` (see ``task_table.py``) maps every task string of the dataset to its
direction, object, container and paired reverse task.
"""

from __future__ import annotations

from typing import Literal

# ---- directions: a forward task does it, its backward task undoes it (the reset skill)
FORWARD, BACKWARD = "forward", "backward"
DIRECTIONS = (FORWARD, BACKWARD)
Direction = Literal["forward", "backward"]


def other_direction(direction: str) -> str:
    return BACKWARD if direction == FORWARD else FORWARD


# ---- the robot and its recording
FPS = 24  # control rate: 10 physics substeps of 1/240 s per action
SIM_ROBOT_TYPE = "widowx_sim"
CAMERA = "top"
ARM_JOINTS = ("waist", "shoulder", "elbow", "forearm_roll", "wrist_angle", "wrist_rotate")
FINGER_JOINTS = ("left_finger", "right_finger")
STATE_NAMES = (
    [f"{j}.pos" for j in ARM_JOINTS]
    + ["ee.x", "ee.y", "ee.z", "ee.qx", "ee.qy", "ee.qz", "ee.qw"]
    + [f"{j}.pos" for j in FINGER_JOINTS]
    + ["gripper_open"]
)
ACTION_NAMES = ("delta_x", "delta_y", "delta_z", "delta_roll", "delta_pitch", "delta_yaw", "gripper")
# The same state and action as LeRobot ``Robot`` features (``widowx``, ``widowx_sim``): lerobot-rollout
# routes only scalar features named ``*.pos``/``*.vel`` to a policy, so every name ends in one of them.
# Value i of ROBOT_STATE_NAMES is value i of STATE_NAMES (radians, metres, world frame); ``ariel-dataset
# label-rewards`` renames a recorded dataset's names to the schema's.
ROBOT_STATE_NAMES = (
    [f"{j}.pos" for j in ARM_JOINTS]
    + ["ee_x.pos", "ee_y.pos", "ee_z.pos", "ee_qx.pos", "ee_qy.pos", "ee_qz.pos", "ee_qw.pos"]
    + [f"{j}.pos" for j in FINGER_JOINTS]
    + ["gripper_open.pos"]
)
ROBOT_ACTION_NAMES = ("ee_x.vel", "ee_y.vel", "ee_z.vel", "ee_roll.vel", "ee_pitch.vel", "ee_yaw.vel", "gripper.vel")
NUM_DISTRACTORS = 2
ENV_STATE_DIM = 7 * (2 + NUM_DISTRACTORS)  # target, container, distractors: xyz + quaternion each

# ---- feature keys (LeRobot's names)
STATE = "observation.state"
ENV_STATE = "observation.environment_state"
ACTION = "action"
REWARD = "next.reward"
DONE = "next.done"
TASK_EMBEDDING = "observation.task_embedding"  # the online phase's continuous task input z
NEXT_STATE_KEYS = (STATE, ENV_STATE)


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


def next_key(key: str) -> str:
    """The column holding the observation after the action: ``observation.next_state`` etc.

    An ``observation.`` key, so LeRobot's processors keep and normalise it like any state input."""
    return key.replace("observation.", "observation.next_", 1)


def is_next_key(key: str) -> bool:
    return key.startswith("observation.next_")


def is_image_key(key: str) -> bool:
    """A camera image, as observed before the action or after it (``observation.next_images.*``)."""
    return key.startswith(("observation.images.", "observation.next_images."))


# ---- env observation <-> dataset feature: the one mapping (the env's dict keys are gym-hil's and LeRobot's)
ENV_TO_FEATURE = {"agent_pos": STATE, "environment_state": ENV_STATE, f"pixels.{CAMERA}": image_key(CAMERA)}


def feature_value(obs: dict, key: str):
    """The value of dataset feature ``key`` in an env observation (``agent_pos``, ``pixels`` ...)."""
    for env_key, feature in ENV_TO_FEATURE.items():
        if feature == key:
            head, _, camera = env_key.partition(".")
            return obs[head][camera] if camera else obs[head]
    if key.startswith("observation.images."):
        return obs["pixels"][key.removeprefix("observation.images.")]
    raise KeyError(f"{key!r} is not an observation feature of the env (known: {sorted(ENV_TO_FEATURE.values())})")


def features(
    image_size: int, cameras: tuple[str, ...] = (CAMERA,), use_videos: bool = False, next_observations: bool = False
) -> dict:
    feats = {
        image_key(cam): {
            "dtype": "video" if use_videos else "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        }
        for cam in cameras
    }
    feats.update(
        {
            STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": list(STATE_NAMES)},
            ENV_STATE: {"dtype": "float32", "shape": (ENV_STATE_DIM,), "names": None},
            ACTION: {"dtype": "float32", "shape": (len(ACTION_NAMES),), "names": list(ACTION_NAMES)},
            REWARD: {"dtype": "float32", "shape": (1,), "names": None},
            DONE: {"dtype": "bool", "shape": (1,), "names": None},
        }
    )
    if next_observations:  # s' stored beside s: training then needs no delta-index queries, and the last action
        # of every episode is a whole transition (its s' exists nowhere else)
        for key in [*NEXT_STATE_KEYS, *map(image_key, cameras)]:
            feats[next_key(key)] = dict(feats[key])
    return feats
