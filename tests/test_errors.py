"""Our errors, uncaught, are one line: the hook lerobot_ariel installs for LeRobot's CLIs (which catch nothing),
for an error raised directly, as the cause or context of another, or re-raised from a DataLoader worker; every
other exception, and every one under ARIEL_TRACEBACK=1, keeps its traceback."""

import os
import subprocess
import sys

import pytest
import torch
from _cli import without_torchcodec_noise
from lerobot_ariel.dataset_tools.inspect import DatasetError

import lerobot_ariel
from lerobot_ariel import errors
from lerobot_ariel.policies.ariel import ARIELConfigError, UnknownTaskError
from lerobot_ariel.tasks import TaskError


@pytest.fixture
def hook(monkeypatch):
    """The installed hook, as lerobot-train would run it, with the previous hook recorded instead of run."""
    passed_on = []
    monkeypatch.setattr(sys, "argv", ["/venv/bin/lerobot-train", "--policy.type=ariel"])
    monkeypatch.setattr(errors._excepthook, "previous", lambda *exc_info: passed_on.append(exc_info[1]))
    monkeypatch.delenv(errors.TRACEBACK_ENV, raising=False)

    def run(exc):
        sys.excepthook(type(exc), exc, exc.__traceback__)
        return passed_on

    return run


def _raise(exc):
    raise exc


def _raised(make):
    """The exception ``make()`` raises, with its traceback, cause and context."""
    try:
        make()
    except BaseException as e:  # noqa: B036 (KeyboardInterrupt included, to hand it to the hook)
        return e
    raise AssertionError("nothing raised")


def test_importing_the_package_installs_the_hook_once():
    assert sys.excepthook is errors._excepthook
    previous = errors._excepthook.previous
    lerobot_ariel.install_excepthook()  # a second import, say
    assert sys.excepthook is errors._excepthook and errors._excepthook.previous is previous
    for cls in (ARIELConfigError, UnknownTaskError, DatasetError, TaskError):
        assert issubclass(cls, errors.ArielError) and issubclass(cls, ValueError)


def test_our_error_is_one_line(hook, capsys):
    assert hook(_raised(lambda: _raise(DatasetError("dataset x has no next.reward")))) == []
    assert capsys.readouterr().err == "lerobot-train: error: dataset x has no next.reward\n"


def test_our_error_as_cause_or_context_is_one_line(hook, capsys):
    def wrapped():
        try:
            raise ARIELConfigError("the inner reason")
        except ARIELConfigError as e:
            raise RuntimeError("LeRobot's wrapper") from e

    def during():
        try:
            raise UnknownTaskError("unknown task 'x'")
        except UnknownTaskError:
            raise KeyError("while handling it")  # noqa: B904 (the implicit context is the point)

    assert hook(_raised(wrapped)) == []
    assert capsys.readouterr().err == "lerobot-train: error: the inner reason\n"
    assert hook(_raised(during)) == []
    assert capsys.readouterr().err == "lerobot-train: error: unknown task 'x'\n"


def test_other_exceptions_and_ariel_traceback_keep_the_traceback(hook, capsys, monkeypatch):
    bug = _raised(lambda: {}["missing"])
    assert hook(bug) == [bug]  # to the previous hook: Python's traceback

    def interrupted():
        try:
            raise DatasetError("x")
        except DatasetError:
            raise KeyboardInterrupt  # noqa: B904

    ctrl_c = _raised(interrupted)
    assert hook(ctrl_c) == [bug, ctrl_c]  # a Ctrl-C is not hidden behind the error it interrupted
    monkeypatch.setenv(errors.TRACEBACK_ENV, "1")
    ours = _raised(lambda: _raise(ARIELConfigError("bad")))
    assert hook(ours) == [bug, ctrl_c, ours]
    assert capsys.readouterr().err == ""


class _BadFrames(torch.utils.data.Dataset):
    def __len__(self):
        return 4

    def __getitem__(self, i):
        raise ARIELConfigError(f"frame {i} holds NaN: run `ariel-dataset validate --dataset.root=DATASET`")


def test_an_error_re_raised_from_a_dataloader_worker_is_its_original_line(hook, capsys):
    # spawn, as lerobot-train does (--dataloader_multiprocessing_context)
    loader = torch.utils.data.DataLoader(_BadFrames(), num_workers=1, batch_size=2, multiprocessing_context="spawn")
    exc = _raised(lambda: next(iter(loader)))
    assert isinstance(exc, ARIELConfigError) and "Original Traceback" in str(exc)  # torch's re-raise
    assert hook(exc) == []
    assert capsys.readouterr().err == (
        "lerobot-train: error: frame 0 holds NaN: run `ariel-dataset validate --dataset.root=DATASET`\n"
    )


@pytest.mark.parametrize("traceback", [False, True])
def test_in_a_real_process(traceback):
    code = "import lerobot_ariel; raise lerobot_ariel.ArielError('what to fix')"
    env = {"ARIEL_TRACEBACK": "1"} if traceback else {}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, **env})  # fmt: skip
    err = without_torchcodec_noise(res.stderr)
    assert res.returncode == 1
    if traceback:
        assert "Traceback (most recent call last)" in err and "ArielError: what to fix" in err
    else:
        assert "Traceback" not in err and err.strip().splitlines()[-1] == "python: error: what to fix"


def test_a_checkpoint_with_removed_options_is_one_line_saying_what_to_delete(tmp_path):
    """lerobot-eval (or ariel-finetune) on a checkpoint written before options were removed: no traceback."""
    import json

    from lerobot_ariel.policies.ariel import ARIELConfig

    ckpt = tmp_path / "old_checkpoint"
    ARIELConfig(device="cpu", encoder="mlp").save_pretrained(ckpt)
    config = json.loads((ckpt / "config.json").read_text())
    (ckpt / "config.json").write_text(json.dumps({**config, "mc_return_bound": False, "meta_batch_size": 8}))
    code = ("import lerobot_ariel; from lerobot.configs.policies import PreTrainedConfig as C; "
            f"C.from_pretrained({str(ckpt)!r})")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    last = without_torchcodec_noise(res.stderr).strip().splitlines()[-1]
    assert res.returncode == 1 and "Traceback" not in without_torchcodec_noise(res.stderr)
    assert "mc_return_bound, meta_batch_size" in last and "delete those keys" in last
