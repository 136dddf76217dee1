"""The task registry in configs/tasks.yaml and its error messages."""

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
