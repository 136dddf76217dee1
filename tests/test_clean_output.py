"""A normal run prints no third-party traceback or warning: LeRobot's video-decoder fallback at most as one line
(lerobot_ariel.quiet), no leaked-semaphore warning from ariel-collect's workers."""

import logging
import os
import re

import pytest
from _cli import run_cli

from lerobot_ariel import quiet

_NOISE = re.compile(r"traceback|warn|leaked|deprecat", re.I)


def _noise(text: str) -> list[str]:
    """The lines (tqdm redraws split at carriage returns) that look like a traceback or a warning, LeRobot's
    one-line decoder fallback aside."""
    return [
        seg for seg in re.split(r"[\r\n]+", text) if _NOISE.search(seg) and quiet.DECODER_FALLBACK_LINE not in seg
    ]


def _assert_clean(res) -> None:
    out = res.stdout + res.stderr
    assert res.returncode == 0, res.stderr[-3000:]
    assert _noise(out) == [], _noise(out)[:20]
    assert out.count(quiet.DECODER_FALLBACK_LINE) <= 1, out[-3000:]


@pytest.fixture
def user_env(tmp_path):
    """The environment of a user who asked for nothing special: offline, a fresh LeRobot home."""
    env = {k: v for k, v in os.environ.items() if k not in ("ARIEL_TRACEBACK", "SVT_LOG", "PYTHONWARNINGS")}
    env.update(HF_HUB_OFFLINE="1", HF_LEROBOT_HOME=str(tmp_path / "lerobot_home"))
    return env


def test_collect_with_workers_and_info_print_no_noise(user_env, tmp_path):
    root = tmp_path / "tiny"
    # Two task pairs over two workers: each worker collects and writes one (a worker killed at the end would
    # leave its semaphores to the resource tracker), and the parent merges them. Videos, as they add the
    # encoder's noise to what an image run prints (one run: each costs three interpreters importing torch).
    res = run_cli(
        "ariel-collect", f"--dataset.root={root}", "--dataset.repo_id=local/clean", "--tasks=duck_in_bowl,cube_in_box",
        "--trajectories_per_task=1", "--steps=4", "--workers=2", "--use_videos=true",
        env=user_env, timeout=300,
    )  # fmt: skip
    _assert_clean(res)
    assert "dataset at" in res.stdout
    res = run_cli("ariel-dataset", "info", f"--dataset.root={root}", env=user_env, timeout=300)
    _assert_clean(res)
    assert "put the cube in the box" in res.stdout


def test_decoder_fallback_is_one_line_once(caplog, monkeypatch):
    """The filter itself, on a logger of its own (the installed one may have said its line in this process)."""
    monkeypatch.delenv("ARIEL_TRACEBACK", raising=False)
    logger = logging.getLogger("test_clean_output.import_utils")
    logger.addFilter(quiet._DecoderFallbackFilter())
    long = "Could not load libtorchcodec.\n[start of libtorchcodec loading traceback]\nTraceback ...\n" * 5
    with caplog.at_level(logging.WARNING, logger=logger.name):
        for _ in range(3):
            logger.warning(f"{long}\n'torchcodec' is installed but cannot be loaded (see the error above). "
                           "Falling back to 'pyav' as a default decoder.")  # fmt: skip
        logger.warning("something else\non two lines")
    assert [r.getMessage() for r in caplog.records] == [quiet.DECODER_FALLBACK_LINE, "something else\non two lines"]


def test_install_is_idempotent():
    quiet.install()
    quiet.install()
    assert logging.getLogger(quiet.DECODER_LOGGER).filters.count(quiet._decoder_filter) == 1
