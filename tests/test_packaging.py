"""The wheel: the LeRobot plug-in name, no generic top-level names, data files included."""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_contents(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path), ROOT],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    (wheel,) = tmp_path.glob("*.whl")
    assert wheel.name.startswith("lerobot_policy_ariel-")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"lerobot_ariel", "lerobot_policy_ariel"}
    assert "lerobot_ariel/configs/tasks.yaml" in names
    assert "lerobot_ariel/assets/wx250s.urdf" in names
    assert "lerobot_ariel/dataset_tools/cli.py" in names
    for module in ("awac_losses", "configuration_ariel", "modeling_ariel", "processor_ariel", "networks"):
        assert f"lerobot_ariel/policies/ariel/{module}.py" in names
    assert "lerobot_ariel/configs/recipes/offline_state_cpu.json" in names
    assert "lerobot_ariel/configs/recipes/offline_image_gpu.json" in names
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("METADATA"))).decode()
    assert "Name: lerobot_policy_ariel" in meta
    scripts = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert all(line.split("=")[0].strip().startswith("ariel-") for line in scripts.splitlines() if "=" in line)
