"""The package's layers: schema <- tasks <- sim <- envs <- policy/tools/robots <- online <- experiments <- scripts,
none upward."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = [
    {"dataset_schema", "errors", "cli_common", "ownership", "graceful_stop"},
    {"tasks", "task_table", "quiet"},
    {"sim"},
    {"envs"},
    {"policies", "scripted", "trial_envs", "practice", "collect", "replay", "dataset_txn", "dataset_tools"}
    | {"robots", "teleoperators"},
    {"online"},
    {"experiments"},
    {"scripts"},
]


def _layer(module: str) -> int:
    for i, names in enumerate(LAYERS):
        if module in names:
            return i
    raise AssertionError(f"lerobot_ariel.{module} is in no layer: add it to LAYERS in {__file__}")


def _imports(path: Path, package: list[str]) -> set[str]:
    """The top-level lerobot_ariel modules (or dataset_tools) that ``path`` imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                parts = base + (node.module.split(".") if node.module else [])
            else:
                parts = (node.module or "").split(".")
            names = [parts] if node.module or not node.level else [base + [a.name] for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for parts in names:
            if parts[0] == "lerobot_ariel" and len(parts) > 1:
                out.add(parts[1])
            elif parts[0] == "dataset_tools":
                out.add("dataset_tools")
    return out


def test_no_module_imports_from_a_layer_above_it():
    wrong = []
    sources = [*(ROOT / "lerobot_ariel").rglob("*.py"), *(ROOT / "dataset_tools").rglob("*.py")]
    for path in sources:
        rel = path.relative_to(ROOT).with_suffix("").parts
        if rel[0] == "dataset_tools":
            package, own = ["lerobot_ariel", "dataset_tools", *rel[1:-1]], "dataset_tools"
        else:
            package, own = list(rel[:-1]), rel[1]
        if own == "__init__":  # the package's own __init__ registers everything: it is the top
            continue
        for target in _imports(path, package):
            if _layer(target) > _layer(own):
                wrong.append(f"{path.relative_to(ROOT)} imports lerobot_ariel.{target}")
    assert not wrong, "\n".join(wrong)
