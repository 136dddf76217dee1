"""The flag parsing every ariel-* command shares (lerobot_ariel.cli_common), in process."""

from dataclasses import dataclass, field

import pytest

from lerobot_ariel.cli_common import DatasetArgs, UsageError, at_least, parse, run, task_names
from lerobot_ariel.tasks import default_registry


@dataclass
class _Config:
    """A command's flags."""

    dataset: DatasetArgs = field(default_factory=DatasetArgs)  # --dataset.root: the data
    steps: int = 30  # steps
    with_images: bool = True  # images
    tasks: str = "train"  # tasks
    directions: dict[str, str] = field(default_factory=dict)  # directions

    def validate(self):
        self.dataset.check()
        at_least(1, steps=self.steps)


def _parse(*argv):
    return parse(_Config, list(argv), "ariel-x")


def test_flags_in_lerobot_style(tmp_path):
    cfg = _parse(f"--dataset.root={tmp_path / 'prior'}", "--steps=5", "--with_images=false",
                 "--tasks=duck_in_bowl,take the duck out of the bowl",
                 "--directions={put the cup on it: forward}")  # fmt: skip
    assert cfg.dataset.root == tmp_path / "prior" and cfg.dataset.repo_id == "local/prior"  # the default repo id
    assert cfg.steps == 5 and cfg.with_images is False and cfg.directions == {"put the cup on it": "forward"}
    assert task_names(cfg.tasks, default_registry()) == ["duck_in_bowl", "duck_out_of_bowl"]
    assert _parse("--dataset.root", "d", "--dataset.repo_id=me/d").dataset.repo_id == "me/d"  # two words, too


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--steps=1"], "--dataset.root is required"),
        (["--dataset.root=d", "--steps=0"], "--steps must be at least 1"),
        (["--dataset.root=d", "--steps=x"], "--steps: Couldn't parse 'x' into an int"),
        (["--dataset.root=d", "--bogus=1"], "unrecognized arguments: --bogus=1"),
        (["--dataset.root=d", "--with_images"], "(booleans take a value: --with_images=true or --with_images=false)"),
        (["--dataset.root=d", "--with_images=maybe"], "--with_images: Couldn't parse 'maybe' into a bool"),
        (["--dataset=d"], "--dataset is a group of flags: give --dataset.root and --dataset.repo_id"),
        (["--dataset.root=d", "--tasks=[a,"], "--tasks: cannot read '[a,'"),
        (["--config_path=/nonexistent.yaml"], "--config_path: [Errno 2]"),
    ],
)
def test_bad_input_is_one_usage_error(argv, message):
    with pytest.raises(UsageError) as e:
        _parse(*argv)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_run_prints_one_line_and_returns_2(capsys):
    assert run("ariel-x", _Config, lambda cfg: 0, ["--steps=0", "--dataset.root=d"]) == 2
    assert capsys.readouterr().err == "ariel-x: error: --steps must be at least 1\n"
    assert run("ariel-x", _Config, lambda cfg: 7, ["--dataset.root=d"]) == 7  # the command's own exit status
    assert run("ariel-x", _Config, lambda cfg: task_names("nope", default_registry()), ["--dataset.root=d"],
               errors=(ValueError,)) == 2  # fmt: skip
    assert capsys.readouterr().err.startswith("ariel-x: error: unknown task 'nope'")


def test_help_lists_every_flag_with_its_comment(capsys):
    with pytest.raises(SystemExit) as e:
        parse(_Config, ["--help"], "ariel-x", "ariel-x: ``a`` command.")
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ariel-x ") and "ariel-x: a command." in out
    for flag in ("--dataset.root", "--dataset.repo_id", "--steps", "--with_images", "--tasks", "--directions"):
        assert flag in out, flag
    assert "--dataset str" not in out  # draccus's group config file, which parse refuses, is not offered


def test_task_names_splits_and_lists():
    reg = default_registry()
    assert task_names("train", reg, forward_only=True) == reg.names(split="train", direction="forward")
    assert task_names("all", reg) == reg.names()
    assert task_names("put the duck in the bowl", reg) == ["duck_in_bowl"]
    with pytest.raises(UsageError, match="--tasks is empty"):
        task_names(" ", reg)
