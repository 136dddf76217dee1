"""The task registry in configs/tasks.yaml and its error messages."""

import json
from functools import partial

import numpy as np
import pytest
import yaml

from lerobot_ariel.tasks import TaskError, TaskRegistry, default_registry, registry_path


def test_training_and_held_out_tasks():
    reg = default_registry()
    train = reg.names(split="train")
    assert len(reg.names(split="train", direction="forward")) >= 8
    assert len(reg.names(split="train", direction="backward")) >= 8
    test = reg.names(split="test")
    train_objects = {reg.tasks[t].object for t in train}
    train_containers = {reg.tasks[t].container for t in train}
    assert any(reg.tasks[t].object not in train_objects for t in test), "no held-out object"
    assert any(reg.tasks[t].container not in train_containers for t in test), "no held-out container"
    assert any(
        reg.tasks[t].object in train_objects
        and reg.tasks[t].container in train_containers
        and reg.tasks[t].object + reg.tasks[t].container
        not in {reg.tasks[u].object + reg.tasks[u].container for u in train}
        for t in test
    ), "no new combination of seen objects and containers"


def test_pairs_and_strings():
    reg = default_registry()
    fwd = reg.get("put the duck in the bowl")
    bwd = reg.get(fwd.reverse)
    assert (fwd.name, bwd.name) == ("duck_in_bowl", "duck_out_of_bowl")
    assert bwd.description == "take the duck out of the bowl" and bwd.reverse == fwd.name
    assert reg.get("lego_on_plate").description == "put the lego brick on the plate"
    assert reg.get("lego_off_plate").description == "take the lego brick off the plate"
    for t in reg.tasks.values():
        assert reg.tasks[t.reverse].reverse == t.name
        assert t.object not in t.distractors and len(t.distractors) == 2


def test_to_dict_is_self_describing():
    table = default_registry().to_dict()
    row = table["take the duck out of the bowl"]
    assert row == {
        "name": "duck_out_of_bowl",
        "direction": "backward",
        "object": "duck",
        "container": "bowl",
        "reverse": "put the duck in the bowl",
        "split": "train",
    }


def _write(tmp_path, data):
    path = tmp_path / "tasks.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_malformed_registries(tmp_path):
    good = yaml.safe_load(registry_path().read_text())
    bad = dict(good, pairs=[{"object": "unicorn", "container": "bowl"}])
    with pytest.raises(TaskError, match="pair 0 names unknown object 'unicorn'"):
        TaskRegistry.from_file(_write(tmp_path, bad))
    bad = dict(good, pairs=[{"object": "duck", "container": "bowl", "distractors": ["cube"]}])
    with pytest.raises(TaskError, match="pair 0 lists 1 distractors, expected 2"):
        TaskRegistry.from_file(_write(tmp_path, bad))
    bad = {k: v for k, v in good.items() if k != "containers"}
    with pytest.raises(TaskError, match="missing or malformed section 'containers'"):
        TaskRegistry.from_file(_write(tmp_path, bad))
    with pytest.raises(TaskError, match="task registry file not found"):
        TaskRegistry.from_file(tmp_path / "nope.yaml")
    (tmp_path / "broken.yaml").write_text("objects: [unclosed")
    with pytest.raises(TaskError, match="is not valid YAML"):
        TaskRegistry.from_file(tmp_path / "broken.yaml")


# --- a user's own registry file, extending the bundled one -------------------------------------------------

USER_REGISTRY = """\
# my_tasks.yaml: added to the bundled registry (configs/tasks.yaml)
objects:
  crate: {phrase: green crate, box: [0.034, 0.030, 0.030], mass: 0.05, rgba: [0.20, 0.70, 0.30, 1]}
containers:
  dish: {phrase: dish, preposition: "on", shape: round, radius: 0.070, success_height: 0.040,
         rgba: [0.90, 0.90, 0.60, 1]}
pairs:
  - {object: crate, container: bowl}                # a new object in a bundled container
  - {object: cube, container: dish, split: test}    # a bundled object on a new container
"""
USER_TASKS = ["crate_in_bowl", "crate_out_of_bowl", "cube_on_dish", "cube_off_dish"]


@pytest.fixture
def user_registry(tmp_path):
    path = tmp_path / "my_tasks.yaml"
    path.write_text(USER_REGISTRY)
    return path


def test_a_user_registry_extends_the_bundled_one(user_registry):
    from lerobot_ariel.tasks import load_registry

    bundled = default_registry()
    reg = load_registry(user_registry)
    assert list(reg.tasks) == [*bundled.tasks, *USER_TASKS]
    assert all(reg.tasks[n] == t for n, t in bundled.tasks.items())  # the bundled tasks do not change
    assert "crate" in reg.objects and "dish" in reg.containers and "crate" not in bundled.objects
    crate = reg.get("put the green crate in the bowl")
    assert (crate.name, crate.reverse, crate.split) == ("crate_in_bowl", "crate_out_of_bowl", "train")
    assert reg.get("cube_off_dish").description == "take the cube off the dish"
    assert reg.names(split="test")[-2:] == ["cube_on_dish", "cube_off_dish"]
    assert len(crate.distractors) == 2 and "crate" not in crate.distractors
    assert reg.to_dict()["take the green crate out of the bowl"]["reverse"] == "put the green crate in the bowl"
    # the same through the other spellings; None or "" is the bundled registry
    assert list(TaskRegistry.from_files([registry_path(), user_registry]).tasks) == list(reg.tasks)
    assert list(bundled.extended(user_registry).tasks) == list(reg.tasks)
    assert load_registry(None) is bundled and load_registry("") is bundled


def test_a_user_mesh_beside_the_registry_file(tmp_path):
    from lerobot_ariel.envs.widowx_env import WidowXPickPlaceEnv
    from lerobot_ariel.tasks import load_registry

    # a small tetrahedron of our own, referred to relative to the registry file
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "wedge.obj").write_text(
        "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nv 0 0 0.03\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    path = tmp_path / "mine.yaml"
    path.write_text(
        "objects:\n  wedge: {mesh: meshes/wedge.obj, mass: 0.04, rgba: [0.8, 0.2, 0.2, 1]}\n"
        "pairs:\n  - {object: wedge, container: box}\n"
    )
    reg = load_registry(path)
    assert reg.objects["wedge"].mesh == str((tmp_path / "meshes" / "wedge.obj").resolve())
    env = WidowXPickPlaceEnv(task="wedge_in_box", obs_type="state", registry=reg)
    try:
        env.reset(seed=0)
        obs, *_ = env.step(env.action_space.sample())
        assert np.isfinite(obs["environment_state"]).all()
    finally:
        env.close()


BAD_USER_FILES = [
    # (file text or None for no file, what the one line must say)
    ("pairs:\n  - {object: foo, container: bowl}\n", "pair 0 names unknown object 'foo'"),
    ("pairs:\n  - {object: duck, container: vase}\n", "pair 0 names unknown container 'vase'"),
    (
        "objects:\n  duck: {box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1]}\n",
        "object 'duck' is already defined in the bundled registry",
    ),
    (
        "containers:\n  bowl: {shape: round, radius: 0.05, success_height: 0.04, rgba: [1, 1, 1, 1]}\n",
        "container 'bowl' is already defined in the bundled registry",
    ),
    ("pairs:\n  - {object: duck, container: bowl}\n", "pair 0 (duck, bowl) defines task 'duck_in_bowl' again"),
    (
        "objects:\n  mini_duck: {phrase: duck, box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 1, 0, 1]}\n"
        "pairs:\n  - {object: mini_duck, container: bowl}\n",
        "description 'put the duck in the bowl' of task 'duck_in_bowl'",
    ),
    (
        "objects:\n  crate: {box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1]}\n"
        "  crate: {box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1]}\n",
        "'crate' is given twice",
    ),
    (
        "objects:\n  crate: {box: [0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1]}\n",
        "object 'crate': box must be a list of 3 numbers > 0",
    ),
    ("objects:\n  crate: {box: [0.03, 0.03, 0.03], rgba: [1, 0, 0, 1]}\n", "object 'crate' lacks 'mass'"),
    (
        "objects:\n  crate: {box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1], colour: red}\n",
        "object 'crate' has unknown field 'colour'",
    ),
    ("objects:\n  crate: {mesh: nowhere.obj, mass: 0.05, rgba: [1, 0, 0, 1]}\n", "mesh 'nowhere.obj' not found"),
    (
        "containers:\n  vase: {shape: tall, success_height: 0.04, rgba: [1, 1, 1, 1]}\n",
        "container 'vase': shape must be 'round' or 'rect'",
    ),
    ("pair:\n  - {object: duck, container: box}\n", "unknown section 'pair'"),
    ("objects: [unclosed\n", "is not valid YAML: line 2, column 1"),
    (None, "task registry file not found"),
]


@pytest.mark.parametrize("text, message", BAD_USER_FILES)
def test_bad_user_files_name_the_entry_to_fix(tmp_path, text, message):
    from lerobot_ariel.tasks import load_registry

    path = tmp_path / "my.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(TaskError) as e:
        load_registry(path)
    assert message in str(e.value) and str(path) in str(e.value)
    assert "\n" not in str(e.value)


def test_the_env_config_builds_and_runs_a_user_task(user_registry):
    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig

    cfg = ArielWidowXEnvConfig(task="crate_in_bowl,put the cube on the dish", registry=str(user_registry),
                               obs_type="pixels_state", episode_length=5)  # fmt: skip
    assert cfg.task_names == ["crate_in_bowl", "cube_on_dish"]
    assert ArielWidowXEnvConfig(task="test", registry=str(user_registry)).task_names[-2:] == USER_TASKS[2:]
    envs = cfg.create_envs(n_envs=1)
    assert list(envs) == ["crate_in_bowl", "cube_on_dish"]
    for name, group in envs.items():
        vec = group[0]
        try:
            obs, _ = vec.reset(seed=0)
            for _ in range(3):
                obs, reward, *_ = vec.step(np.zeros((1, 7), np.float32))
            assert obs["pixels"]["top"].shape == (1, 48, 48, 3) and obs["environment_state"].shape == (1, 28)
            assert vec.call("task")[0] == name
        finally:
            vec.close()
    single = ArielWidowXEnvConfig(task="crate_in_bowl", registry=str(user_registry), obs_type="state")
    vec = single.create_envs(n_envs=1)[single.type][0]
    try:
        vec.reset(seed=0)
        assert vec.call("task_description")[0] == "put the green crate in the bowl"
    finally:
        vec.close()
    with pytest.raises(TaskError, match="unknown task 'crate_in_bowl'"):
        ArielWidowXEnvConfig(task="crate_in_bowl")  # without the file, the user's tasks are unknown


def test_widowx_sim_and_finetune_worlds_take_the_user_registry(user_registry, tmp_path):
    from dataclasses import replace

    from lerobot_ariel.envs.configuration_ariel_widowx import ArielWidowXEnvConfig
    from lerobot_ariel.online.config import FinetuneConfig
    from lerobot_ariel.online.worlds import make_worlds
    from lerobot_ariel.robots.widowx_sim import WidowXSimConfig

    robot_cfg = WidowXSimConfig(task="cube_on_dish", registry=str(user_registry))
    assert robot_cfg.task == "cube_on_dish"
    with pytest.raises(TaskError, match="unknown task 'cube_on_dish'"):
        replace(robot_cfg, registry=None)
    # the gym env's worlds (training and evaluation) and widowx_sim's, from --env.registry
    env = ArielWidowXEnvConfig(task="crate_in_bowl", registry=str(user_registry))
    for robot in (None, WidowXSimConfig(id="t")):
        cfg = FinetuneConfig(env=env, robot=robot, eval_episodes=1, output_dir=tmp_path / "ft")
        train, ev = make_worlds(cfg, "pixels_agent_pos", 48)
        try:
            assert (train.forward_task, train.backward_task) == ("crate_in_bowl", "crate_out_of_bowl")
            assert train.task_description() == "put the green crate in the bowl"
            assert ev is not None and ev.forward_task == "crate_in_bowl"
        finally:
            train.close()
            ev.close()


# --- the command lines with a user registry --------------------------------------------------------------


def test_ariel_collect_on_the_users_tasks(user_registry, tmp_path):
    from _cli import run_cli

    from lerobot_ariel.task_table import dataset_tasks, read_task_table

    root = tmp_path / "mine"
    res = run_cli(
        "ariel-collect", f"--dataset.root={root}", f"--registry={user_registry}", "--tasks=crate_in_bowl,cube_on_dish",
        "--trajectories_per_task=1", "--steps=5", "--with_images=false", "--workers=1",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "| put the green crate in the bowl | forward | 1 |" in res.stdout
    descriptions = {default_registry().extended(user_registry).tasks[n].description: n for n in USER_TASKS}
    assert sorted(dataset_tasks(root)) == sorted(descriptions)
    table = read_task_table(root)  # the dataset describes the user's tasks itself: no registry needed
    assert {row["name"] for row in table.values()} == set(USER_TASKS)
    assert table["take the cube off the dish"] == {
        "name": "cube_off_dish", "direction": "backward", "object": "cube", "container": "dish",
        "reverse": "put the cube on the dish", "split": "test",
    }  # fmt: skip
    config = json.loads((root / "meta" / "ariel_collection.json").read_text())["config"]
    assert config["registry"] == str(user_registry) and len(config["registry_sha1"]) == 40
    # the same command again is a no-op (its settings, the file's digest included, are those stored)
    res = run_cli(
        "ariel-collect", f"--dataset.root={root}", f"--registry={user_registry}", "--tasks=crate_in_bowl,cube_on_dish",
        "--trajectories_per_task=1", "--steps=5", "--with_images=false", "--workers=1",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]


def test_ariel_finetune_and_lerobot_eval_on_a_user_pair(offline, user_registry, tmp_path):
    from _cli import run_cli

    prior, policy_dir = offline
    out = tmp_path / "ft"
    res = run_cli(
        "ariel-finetune", f"--policy.path={policy_dir}", "--env.type=ariel_widowx", f"--env.registry={user_registry}",
        "--env.task=crate_in_bowl", f"--prior.root={prior}", f"--output_dir={out}", "--total_trials=2",
        "--trajectory_length=5", "--warmup_trajectories=1", "--updates_per_trajectory=1", "--batch_size=8",
        "--eval_every=2", "--eval_episodes=1",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"] == 2 and summary["target_task"] == "put the green crate in the bowl"
    final = out / "final" / "pretrained_model"
    config = json.loads((final / "config.json").read_text())
    assert {"put the green crate in the bowl", "take the green crate out of the bowl"} <= set(config["task_embeddings"])
    res = run_cli(
        "lerobot-eval", f"--policy.path={final}", "--policy.device=cpu", "--env.type=ariel_widowx",
        f"--env.registry={user_registry}", "--env.task=crate_in_bowl", "--env.obs_type=state",
        "--env.episode_length=5", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    assert "pc_success" in (tmp_path / "eval" / "eval_info.json").read_text()


def _last_line_error(res, prog: str, *parts: str) -> None:
    from _cli import without_torchcodec_noise

    err = without_torchcodec_noise(res.stderr)
    assert res.returncode != 0, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    last = [ln for ln in err.splitlines() if ln.strip()][-1]
    assert last.startswith(f"{prog}: error: task registry ") and all(p in last for p in parts), last


CLI_BAD_FILES = {
    "unknown_object": ("pairs:\n  - {object: foo, container: bowl}\n", ["pair 0 names unknown object 'foo'"]),
    "duplicate": (
        "objects:\n  teddy: {box: [0.03, 0.03, 0.03], mass: 0.05, rgba: [1, 0, 0, 1]}\n",
        ["object 'teddy' is already defined in the bundled registry", "another name"],
    ),
    "invalid_yaml": ("pairs: [{object: duck\n", ["is not valid YAML"]),
    "missing": (None, ["file not found"]),
}


@pytest.mark.parametrize("case", list(CLI_BAD_FILES))
def test_bad_user_files_are_one_line_in_ariel_collect(tmp_path, case):
    from _cli import run_cli, run_cli_warm

    text, parts = CLI_BAD_FILES[case]
    path = tmp_path / "my.yaml"
    if text is not None:
        path.write_text(text)
    # one as a user runs it, the others forked warm
    run = partial(run_cli, cold=True) if case == "unknown_object" else run_cli_warm
    res = run("ariel-collect", f"--dataset.root={tmp_path / 'd'}", f"--registry={path}", "--tasks=duck_in_bowl",
              "--trajectories_per_task=1", "--steps=5", "--with_images=false", "--workers=1")  # fmt: skip
    _last_line_error(res, "ariel-collect", str(path), *parts)
    assert res.returncode == 2 and not (tmp_path / "d").exists()


# the same TaskError in both (raised while LeRobot parses --env.*): one case each, the others are in ariel-collect's
@pytest.mark.parametrize("case", ["unknown_object", "duplicate"])
def test_bad_user_files_are_one_line_in_lerobot_eval_and_ariel_finetune(offline, tmp_path, case):
    from _cli import run_cli, run_cli_warm

    prior, policy_dir = offline
    text, parts = CLI_BAD_FILES[case]
    path = tmp_path / "my.yaml"
    if text is not None:
        path.write_text(text)
    common = ["--env.type=ariel_widowx", f"--env.registry={path}", "--env.task=duck_in_box"]
    if case == "unknown_object":
        res = run_cli("lerobot-eval", f"--policy.path={policy_dir}", "--policy.device=cpu", *common,
                      "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={tmp_path / 'eval'}")  # fmt: skip
        _last_line_error(res, "lerobot-eval", str(path), *parts)
    else:
        res = run_cli_warm("ariel-finetune", f"--policy.path={policy_dir}", *common, f"--prior.root={prior}",
                      f"--output_dir={tmp_path / 'ft'}", "--total_trials=1")  # fmt: skip
        _last_line_error(res, "ariel-finetune", str(path), *parts)
        assert not (tmp_path / "ft").exists()


def test_dataset_tools_take_the_user_registry(user_registry, tmp_path):
    from lerobot_ariel.dataset_tools.inspect import DatasetError
    from lerobot_ariel.dataset_tools.label_rewards import task_table
    from lerobot_ariel.dataset_tools.roboverse import parse_task_map
    from lerobot_ariel.dataset_tools.task_rows import task_row

    assert parse_task_map("0=crate_in_bowl,1=duck_in_bowl", str(user_registry))[0]["name"] == "crate_in_bowl"
    assert task_row("cube_off_dish", registry=str(user_registry))[1]["reverse"] == "put the cube on the dish"
    assert set(task_table(["put the green crate in the bowl"], {}, str(user_registry))) == {
        "put the green crate in the bowl"
    }
    with pytest.raises(DatasetError, match="'crate_in_bowl' is not a registry task"):
        task_row("crate_in_bowl")
    with pytest.raises(DatasetError, match="task registry file not found"):  # not "tasks ... are not registry tasks"
        task_table(["put the green crate in the bowl"], {}, str(tmp_path / "nope.yaml"))
