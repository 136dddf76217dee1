"""Task-table rows for task strings, from the registry or from a given direction."""

from __future__ import annotations

from lerobot_ariel.tasks import TaskError, TaskRegistry, load_registry

from .inspect import DatasetError


def resolve_registry(registry: TaskRegistry | str | None) -> TaskRegistry:
    """A registry, or the bundled one extended by the user's file (``--registry``); a bad file: DatasetError."""
    if isinstance(registry, TaskRegistry):
        return registry
    try:
        return load_registry(registry)
    except TaskError as e:  # one line, as every dataset error
        raise DatasetError(str(e)) from None


def task_row(spec: str, direction: str | None = None, registry: TaskRegistry | str | None = None) -> tuple[str, dict]:
    """(task string, table row) for a registry task (name or description) or ``"string:forward"``.

    A registry task brings its direction, object, container and reverse task; any other string needs a
    direction, given as ``direction`` or as a ``:forward`` / ``:backward`` suffix. ``registry``: a registry or
    a user's registry file extending the bundled one (``--registry``); None: the bundled one.
    """
    if spec.endswith((":forward", ":backward")):
        spec, direction = spec.rsplit(":", 1)
    registry = resolve_registry(registry)
    try:
        task = registry.get(spec)
    except TaskError:
        if direction is None:
            raise DatasetError(f"{spec!r} is not a registry task; append ':forward' or ':backward'") from None
        if direction not in ("forward", "backward"):
            raise DatasetError(f"direction of {spec!r} must be 'forward' or 'backward', got {direction!r}") from None
        return spec, {"name": spec, "direction": direction, "object": None, "container": None, "reverse": None,
                      "split": "external"}  # fmt: skip
    return task.description, registry.to_dict()[task.description]
