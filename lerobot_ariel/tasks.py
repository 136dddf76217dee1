"""The task registry: objects, containers and the (object, container, direction) tasks built from them.

The registry lives in ``configs/tasks.yaml`` (installed as ``lerobot_ariel.configs``) and is also
stored with every dataset, so that a consumer can tell forward from backward tasks without our code.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Literal

import yaml

from .dataset_schema import BACKWARD, FORWARD, NUM_DISTRACTORS, Direction
from .errors import ArielError

SPLITS = ("train", "test")


class TaskError(ArielError):
    """A task name or registry entry that cannot be used."""


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    phrase: str
    rgba: tuple[float, float, float, float]
    mass: float
    split: str
    mesh: str | None = None  # path inside pybullet_data
    scale: float = 1.0
    box: tuple[float, float, float] | None = None  # full extents of a box-shaped object


@dataclass(frozen=True)
class ContainerSpec:
    name: str
    phrase: str
    preposition: Literal["in", "on"]
    shape: Literal["round", "rect"]
    wall_height: float
    success_height: float
    rgba: tuple[float, float, float, float]
    split: str
    radius: float = 0.0
    half_extents: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Task:
    name: str
    description: str
    object: str
    container: str
    direction: Direction
    reverse: str
    split: str
    distractors: tuple[str, ...]


def _backward_words(preposition: str) -> tuple[str, str]:
    return ("out of", "out_of") if preposition == "in" else ("off", "off")


class TaskRegistry:
    def __init__(self, data: dict, source: str = "<dict>"):
        self.source = source
        try:
            self.objects = {k: _object(k, v) for k, v in data["objects"].items()}
            self.containers = {k: _container(k, v) for k, v in data["containers"].items()}
            pairs = data["pairs"]
        except (KeyError, TypeError) as e:
            raise TaskError(f"task registry {source}: missing or malformed section {e}") from e
        self.tasks: dict[str, Task] = {}
        train_objects = [n for n, o in self.objects.items() if o.split == "train"]
        for i, pair in enumerate(pairs):
            self._add_pair(i, pair, train_objects)
        self._by_description = {t.description: t for t in self.tasks.values()}

    def _add_pair(self, i: int, pair: dict, train_objects: list[str]) -> None:
        obj, cont = pair.get("object"), pair.get("container")
        if obj not in self.objects:
            raise TaskError(f"task registry {self.source}: pair {i} names unknown object {obj!r}")
        if cont not in self.containers:
            raise TaskError(f"task registry {self.source}: pair {i} names unknown container {cont!r}")
        split = pair.get("split", "train")
        if split not in SPLITS:
            raise TaskError(f"task registry {self.source}: pair {i} has split {split!r}, expected one of {SPLITS}")
        distractors = pair.get("distractors")
        if distractors is None:
            others = [o for o in train_objects if o != obj]
            start = train_objects.index(obj) if obj in train_objects else 0
            distractors = [others[(start + k) % len(others)] for k in range(NUM_DISTRACTORS)]
        if len(distractors) != NUM_DISTRACTORS:
            # every scene has the same observation size (environment_state), so the count is fixed
            raise TaskError(
                f"task registry {self.source}: pair {i} lists {len(distractors)} distractors, "
                f"expected {NUM_DISTRACTORS}"
            )
        for d in distractors:
            if d not in self.objects or d == obj:
                raise TaskError(f"task registry {self.source}: pair {i} has a bad distractor {d!r}")
        c = self.containers[cont]
        o_phrase, c_phrase = self.objects[obj].phrase, c.phrase
        back_text, back_name = _backward_words(c.preposition)
        fwd = f"{obj}_{c.preposition}_{cont}"
        bwd = f"{obj}_{back_name}_{cont}"
        for t in (
            Task(
                fwd,
                f"put the {o_phrase} {c.preposition} the {c_phrase}",
                obj,
                cont,
                FORWARD,
                bwd,
                split,
                tuple(distractors),
            ),
            Task(
                bwd,
                f"take the {o_phrase} {back_text} the {c_phrase}",
                obj,
                cont,
                BACKWARD,
                fwd,
                split,
                tuple(distractors),
            ),
        ):
            if t.name in self.tasks:
                raise TaskError(f"task registry {self.source}: task {t.name!r} is defined twice")
            self.tasks[t.name] = t

    # --- lookup -----------------------------------------------------------------------------
    def get(self, key: str) -> Task:
        """A task by name (``duck_in_bowl``) or by its description (``put the duck in the bowl``)."""
        if key in self.tasks:
            return self.tasks[key]
        if key in self._by_description:
            return self._by_description[key]
        raise TaskError(f"unknown task {key!r}; known tasks: {', '.join(self.tasks)}")

    def names(self, split: str | None = None, direction: str | None = None) -> list[str]:
        return [
            t.name
            for t in self.tasks.values()
            if (split is None or t.split == split) and (direction is None or t.direction == direction)
        ]

    def to_dict(self) -> dict:
        """A self-describing table: task string -> direction, object, container, paired reverse task."""
        return {
            t.description: {
                "name": t.name,
                "direction": t.direction,
                "object": t.object,
                "container": t.container,
                "reverse": self.tasks[t.reverse].description,
                "split": t.split,
            }
            for t in self.tasks.values()
        }

    @classmethod
    def from_file(cls, path: str | Path) -> TaskRegistry:
        path = Path(path)
        try:
            data = yaml.safe_load(path.read_text())
        except FileNotFoundError as e:
            raise TaskError(f"task registry file not found: {path}") from e
        except yaml.YAMLError as e:
            raise TaskError(f"task registry {path} is not valid YAML: {e}") from e
        return cls(data, source=str(path))


def _object(name: str, v: dict) -> ObjectSpec:
    if ("mesh" in v) == ("box" in v):
        raise TaskError(f"object {name!r}: give exactly one of 'mesh' or 'box'")
    return ObjectSpec(
        name=name,
        phrase=v.get("phrase", name),
        rgba=tuple(v["rgba"]),
        mass=float(v["mass"]),
        split=v.get("split", "train"),
        mesh=v.get("mesh"),
        scale=float(v.get("scale", 1.0)),
        box=tuple(v["box"]) if "box" in v else None,
    )


def _container(name: str, v: dict) -> ContainerSpec:
    if v.get("shape") not in ("round", "rect"):
        raise TaskError(f"container {name!r}: shape must be 'round' or 'rect'")
    return ContainerSpec(
        name=name,
        phrase=v.get("phrase", name),
        preposition=v.get("preposition", "in"),
        shape=v["shape"],
        wall_height=float(v.get("wall_height", 0.0)),
        success_height=float(v["success_height"]),
        rgba=tuple(v["rgba"]),
        split=v.get("split", "train"),
        radius=float(v.get("radius", 0.0)),
        half_extents=tuple(v.get("half_extents", (0.0, 0.0))),
    )


def registry_path() -> Path:
    return Path(str(resources.files("lerobot_ariel.configs") / "tasks.yaml"))


@lru_cache(maxsize=1)
def default_registry() -> TaskRegistry:
    return TaskRegistry.from_file(registry_path())


__all__ = ["NUM_DISTRACTORS", "ContainerSpec", "ObjectSpec", "Task", "TaskError", "TaskRegistry", "default_registry"]
