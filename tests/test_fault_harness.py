"""benchmarks/fault_harness.py at a small scale: bus faults at every packet of a short WidowX trial, and SIGINT
and SIGTERM inside its I/O, all failing safe; and the harness catches the arm that would not have."""

import importlib.util
import json
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

HARNESS = Path(__file__).resolve().parents[1] / "benchmarks" / "fault_harness.py"


def test_every_fault_and_signal_fails_safe(tmp_path):
    res = subprocess.run([sys.executable, str(HARNESS), "--steps", "3", "--every", "4", "--json", tmp_path / "r.json"],
                         capture_output=True, text=True, timeout=900)  # fmt: skip
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    result = json.loads((tmp_path / "r.json").read_text())
    assert result["violations"] == [] and result["injections"] >= 120
    endings = result["endings"]
    for ending in ("widowx:dead:held", "widowx:sigint:parked", "widowx:two_sigints:emergency",
                   "widowx:burst:connect_failed", "widowx_sim:sigterm:parked"):  # fmt: skip
        assert endings.get(ending, 0) > 0, (ending, endings)
    assert "| widowx | glitch | completed" in res.stdout


@contextmanager
def _harness_module():
    spec = importlib.util.spec_from_file_location("fault_harness_under_test", HARNESS)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    yield module


@pytest.mark.parametrize("unsafe", ["torque_off_on_a_fault", "no_parking_before_torque_off"])
def test_the_harness_catches_an_arm_that_drops(unsafe, monkeypatch, tmp_path):
    """The harness is not vacuous: yesterday's robot (torque off on a bus failure) and one that releases the
    arm where it is fail it."""
    from lerobot_ariel.robots.widowx import WidowX

    monkeypatch.setenv("HF_LEROBOT_CALIBRATION", str(tmp_path))
    if unsafe == "torque_off_on_a_fault":
        guard = WidowX._bus_guard

        @contextmanager
        def dropping_guard(self, doing):
            try:
                with guard(self, doing):
                    yield
            except ConnectionError:
                self._torque_off()
                raise

        monkeypatch.setattr(WidowX, "_bus_guard", dropping_guard)
    else:
        monkeypatch.setattr(WidowX, "park", lambda self: setattr(self, "parked", True))
    with _harness_module() as harness:
        args = type("A", (), {"steps": 3, "every": 9, "seed": 0})()
        try:
            _, problems, _ = harness.run_widowx(args)
        except SystemExit as e:  # already the clean episode fails
            problems = [str(e)]
    caught = ("away from the parking pose", "without the arm parked and released")
    assert any(c in p for p in problems for c in caught), problems[:5]
