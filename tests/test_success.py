"""Each success test, with the target placed by hand inside and outside every container."""

import numpy as np
import pytest

from lerobot_ariel.sim.objects import FLOOR_THICKNESS
from lerobot_ariel.tasks import default_registry

REG = default_registry()
# one task per container, training and held-out containers alike
TASK_PER_CONTAINER = {}
for t in REG.tasks.values():
    if t.direction == "forward":
        TASK_PER_CONTAINER.setdefault(t.container, t.name)


def _place(env, xyz):
    env.scene.sim.set_pose(env.scene.target.uid, xyz)


@pytest.mark.parametrize("container", sorted(TASK_PER_CONTAINER))
def test_success_tests_for_each_container(make_env, container):
    env = make_env(task=TASK_PER_CONTAINER[container], obs_type="state")
    env.reset(seed=3)
    scene = env.scene
    table = scene.settings.table_z
    cpos, _ = scene.sim.pose(scene.container.uid)
    half_h = scene.target.half_extents[2]
    resting_in = [cpos[0], cpos[1], table + FLOOR_THICKNESS + half_h]

    _place(env, resting_in)
    assert scene.success("forward") and not scene.success("backward")

    # near the rim, still inside
    spec = scene.container_spec
    reach = spec.radius if spec.shape == "round" else min(spec.half_extents)
    _place(env, [cpos[0] + 0.8 * reach, cpos[1], table + FLOOR_THICKNESS + half_h])
    assert scene.success("forward")

    # held above the container: neither
    _place(env, [cpos[0], cpos[1], table + spec.success_height + 0.03])
    assert not scene.success("forward") and not scene.success("backward")

    # on the table, outside the container, inside the spawn area: backward success
    xy = scene.sample_free_point(np.random.default_rng(0), scene.target.radius)
    _place(env, [xy[0], xy[1], table + half_h])
    assert scene.success("backward") and not scene.success("forward")

    # just outside the rim
    outer = spec.radius if spec.shape == "round" else spec.half_extents[0]
    _place(env, [cpos[0] + outer + 0.02, cpos[1], table + half_h])
    assert not scene.success("forward")

    # outside the spawn area: not a valid reset
    _place(env, [scene.settings.spawn_high[0] + 0.03, cpos[1], table + half_h])
    assert not scene.success("backward")


def test_reward_follows_the_current_direction(make_env):
    env = make_env(task="duck_in_bowl", obs_type="state")
    env.reset(seed=0)
    cpos, _ = env.scene.sim.pose(env.scene.container.uid)
    _place(env, [cpos[0], cpos[1], env.scene.settings.table_z + 0.03])
    _, r, _, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert r == 1.0 and info["is_success"]
    env.switch_direction()
    _, r, _, _, info = env.step(np.zeros(7, dtype=np.float32))
    assert r == 0.0 and not info["is_success"] and info["direction"] == "backward"


def test_backward_task_starts_inside_the_container(make_env):
    env = make_env(task="duck_out_of_bowl", obs_type="state")
    for seed in range(5):
        env.reset(seed=seed)
        assert env.scene.success("forward"), seed
        assert not env.scene.success("backward")


def test_forward_task_starts_outside_the_container(make_env):
    env = make_env(task="cube_in_box", obs_type="state")
    for seed in range(5):
        env.reset(seed=seed)
        assert env.scene.success("backward"), seed
