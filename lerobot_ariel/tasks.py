"""The task registry: objects, containers and the (object, container, direction) tasks built from them.

The registry lives in ``configs/tasks.yaml`` (installed as ``lerobot_ariel.configs``) and is also
stored with every dataset, so that a consumer can tell forward from backward tasks without our code.

A user adds objects, containers and pairs of their own with a YAML file in the same format
(``--env.registry=my_tasks.yaml``, ``ariel-collect --registry=...``): :func:`load_registry` gives the
bundled registry **extended** by it. Every section of that file is optional, its entries may use the bundled
objects and containers, and a name the bundled registry already has is an error (the bundled tasks, and so
the prior data and policies made from them, never change under a user's file).
"""

from __future__ import annotations

import os
import re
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


SECTIONS = ("version", "objects", "containers", "pairs")
_NAME = re.compile(r"[A-Za-z0-9_]+")


class TaskRegistry:
    """Objects, containers and the tasks of each (object, container) pair, from one YAML mapping.

    ``base``: a registry this one extends (its entries come first and stay as they are); then every section
    of ``data`` is optional, and a name ``base`` already has is an error. ``base_dir``: where relative mesh
    paths are looked up first (the YAML file's folder), before ``pybullet_data``."""

    def __init__(
        self, data: dict, source: str = "<dict>", base: TaskRegistry | None = None, base_dir: str | Path | None = None
    ):
        self.source = source
        self.sources: tuple[str, ...] = (*base.sources, source) if base else (source,)
        where = f"task registry {source}"
        if not isinstance(data, dict) and not (base is not None and data is None):  # an empty user file is fine
            raise TaskError(f"{where}: expected a mapping with the sections objects, containers, pairs")
        data = data or {}
        unknown = [k for k in data if k not in SECTIONS]
        if unknown:
            raise TaskError(f"{where}: unknown section {unknown[0]!r}; the sections are {', '.join(SECTIONS[1:])}")
        sections = {}
        for key, kind in (("objects", dict), ("containers", dict), ("pairs", list)):
            value = data.get(key)
            if value is None and base is not None:
                value = kind()
            if not isinstance(value, kind):
                if base is None and value is None:
                    raise TaskError(f"{where}: missing or malformed section {key!r}")
                raise TaskError(f"{where}: section {key!r} must be a {'mapping' if kind is dict else 'list'}")
            sections[key] = value
        self._origin: dict[tuple[str, str], str] = dict(base._origin) if base else {}
        self.objects: dict[str, ObjectSpec] = dict(base.objects) if base else {}
        self.containers: dict[str, ContainerSpec] = dict(base.containers) if base else {}
        self.tasks: dict[str, Task] = dict(base.tasks) if base else {}
        for kind, table, make in (("object", self.objects, _object), ("container", self.containers, _container)):
            for name, entry in sections[kind + "s"].items():
                if not isinstance(name, str) or not _NAME.fullmatch(name):
                    raise TaskError(f"{where}: {kind} name {name!r} may hold only letters, digits and '_' "
                                    "(it becomes part of task names)")  # fmt: skip
                if name in table:
                    raise TaskError(f"{where}: {kind} {name!r} is already defined in {_named(self._origin[kind, name])}"
                                    "; give yours another name (your file adds to it)")  # fmt: skip
                if not isinstance(entry, dict):
                    raise TaskError(f"{where}: {kind} {name!r} must be a mapping of its fields")
                try:
                    table[name] = make(name, entry, base_dir)
                except TaskError as e:
                    raise TaskError(f"{where}: {e}") from None
                self._origin[kind, name] = source
        train_objects = [n for n, o in self.objects.items() if o.split == "train"]
        for i, pair in enumerate(sections["pairs"]):
            self._add_pair(i, pair, train_objects)
        self._by_description = {t.description: t for t in self.tasks.values()}

    def _add_pair(self, i: int, pair: dict, train_objects: list[str]) -> None:
        if not isinstance(pair, dict):
            raise TaskError(f"task registry {self.source}: pair {i} must be a mapping like "
                            "{object: duck, container: bowl}")  # fmt: skip
        unknown = [k for k in pair if k not in ("object", "container", "split", "distractors")]
        if unknown:
            raise TaskError(f"task registry {self.source}: pair {i} has unknown field {unknown[0]!r}; "
                            "its fields are object, container, split, distractors")  # fmt: skip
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
        if not isinstance(distractors, list):
            raise TaskError(f"task registry {self.source}: pair {i}: distractors must be a list of object names")
        if len(distractors) != NUM_DISTRACTORS:
            # every scene has the same observation size (environment_state), so the count is fixed
            raise TaskError(
                f"task registry {self.source}: pair {i} lists {len(distractors)} distractors, "
                f"expected {NUM_DISTRACTORS}"
            )
        for d in distractors:
            if d not in self.objects or d == obj or distractors.count(d) > 1:
                raise TaskError(f"task registry {self.source}: pair {i} has a bad distractor {d!r}")
        c = self.containers[cont]
        o_phrase, c_phrase = self.objects[obj].phrase, c.phrase
        back_text, back_name = _backward_words(c.preposition)
        fwd = f"{obj}_{c.preposition}_{cont}"
        bwd = f"{obj}_{back_name}_{cont}"
        descriptions = {t.description: t.name for t in self.tasks.values()}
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
                where = self._origin.get(("task", t.name), self.source)
                raise TaskError(f"task registry {self.source}: pair {i} ({obj}, {cont}) defines task {t.name!r} "
                                f"again (already in {_named(where)})")  # fmt: skip
            if t.description in descriptions:
                raise TaskError(f"task registry {self.source}: pair {i} ({obj}, {cont}) gives task {t.name!r} the "
                                f"description {t.description!r} of task {descriptions[t.description]!r}; change "
                                "the object's or the container's phrase")  # fmt: skip
            self.tasks[t.name] = t
            self._origin["task", t.name] = self.source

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
    def from_file(cls, path: str | Path, base: TaskRegistry | None = None) -> TaskRegistry:
        """The registry in the YAML file at ``path``; with ``base``, ``base`` extended by it."""
        path = Path(path)
        try:
            data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # a SafeLoader
        except FileNotFoundError as e:
            raise TaskError(f"task registry file not found: {path}") from e
        except IsADirectoryError as e:
            raise TaskError(f"task registry {path} is a directory, not a YAML file") from e
        except UnicodeDecodeError as e:
            raise TaskError(f"task registry {path} is not a text (YAML) file") from e
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
            raise TaskError(f"task registry {path} is not valid YAML: {at}{getattr(e, 'problem', None) or e}") from e
        return cls(data, source=str(path), base=base, base_dir=path.parent)

    @classmethod
    def from_files(cls, paths: list[str | Path]) -> TaskRegistry:
        """The first file's registry extended by each of the others in turn."""
        registry = None
        for path in paths:
            registry = cls.from_file(path, base=registry)
        if registry is None:
            raise TaskError("no task registry files given")
        return registry

    def extended(self, path: str | Path) -> TaskRegistry:
        """A new registry: this one plus the objects, containers and pairs of the YAML file at ``path``."""
        return TaskRegistry.from_file(path, base=self)


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but a key given twice in one mapping (two objects of one name) is an error,
    not silently the last one."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"{key!r} is given twice in one mapping", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_OBJECT_FIELDS = ("phrase", "mesh", "box", "scale", "mass", "rgba", "split")
_CONTAINER_FIELDS = ("phrase", "preposition", "shape", "radius", "half_extents", "wall_height", "success_height",
                     "rgba", "split")  # fmt: skip


def _fields(kind: str, name: str, v: dict, known: tuple[str, ...]) -> None:
    unknown = [k for k in v if k not in known]
    if unknown:
        raise TaskError(f"{kind} {name!r} has unknown field {unknown[0]!r}; its fields are {', '.join(known)}")


def _number(kind: str, name: str, v: dict, key: str, default: float | None = None, low: float = 0.0,
            strict: bool = True) -> float:  # fmt: skip
    """``v[key]`` as a float above ``low`` (at least ``low`` unless ``strict``); required when no default."""
    if key not in v:
        if default is None:
            raise TaskError(f"{kind} {name!r} lacks {key!r}")
        return default
    x = v[key]
    if isinstance(x, bool) or not isinstance(x, int | float) or not (x > low if strict else x >= low):
        raise TaskError(f"{kind} {name!r}: {key} must be a number {'>' if strict else '>='} {low:g}, got {x!r}")
    return float(x)


def _numbers(kind: str, name: str, v: dict, key: str, n: int, unit: bool = False) -> tuple[float, ...]:
    """``v[key]`` as a tuple of ``n`` floats, each > 0 (``unit``: each in [0, 1], a colour)."""
    x = v.get(key)
    ok = isinstance(x, list | tuple) and len(x) == n
    ok = ok and all(not isinstance(e, bool) and isinstance(e, int | float) for e in x)
    ok = ok and all((0 <= e <= 1) if unit else e > 0 for e in x)
    if not ok:
        span = "in [0, 1]" if unit else "> 0 (metres)"
        raise TaskError(f"{kind} {name!r}: {key} must be a list of {n} numbers {span}, got {x!r}")
    return tuple(float(e) for e in x)


def _split(kind: str, name: str, v: dict) -> str:
    split = v.get("split", "train")
    if split not in SPLITS:
        raise TaskError(f"{kind} {name!r}: split must be one of {SPLITS}, got {split!r}")
    return split


def _phrase(kind: str, name: str, v: dict) -> str:
    phrase = v.get("phrase", name)
    if not isinstance(phrase, str) or not phrase.strip():
        raise TaskError(f"{kind} {name!r}: phrase must be a non-empty string (it goes into the task description)")
    return " ".join(phrase.split())


def _mesh_path(name: str, mesh, base_dir: str | Path | None) -> str:
    """An absolute path, a path beside the registry file, or a path inside ``pybullet_data`` (kept relative)."""
    import pybullet_data

    if not isinstance(mesh, str) or not mesh.lower().endswith(".obj"):
        raise TaskError(f"object {name!r}: mesh must be the path of a Wavefront .obj file, got {mesh!r}")
    candidates = [Path(mesh)] if os.path.isabs(mesh) else []
    if not candidates and base_dir is not None:
        candidates.append(Path(base_dir) / mesh)
    for path in candidates:
        if path.is_file():
            return str(path.resolve())
    if not os.path.isabs(mesh) and (Path(pybullet_data.getDataPath()) / mesh).is_file():
        return mesh
    looked = " and ".join([str(Path(base_dir or ".") / mesh) if not os.path.isabs(mesh) else mesh]
                          + ([] if os.path.isabs(mesh) else ["pybullet_data"]))  # fmt: skip
    raise TaskError(f"object {name!r}: mesh {mesh!r} not found (looked in {looked})")


def _object(name: str, v: dict, base_dir: str | Path | None = None) -> ObjectSpec:
    kind = "object"
    _fields(kind, name, v, _OBJECT_FIELDS)
    if ("mesh" in v) == ("box" in v):
        raise TaskError(f"object {name!r}: give exactly one of 'mesh' or 'box'")
    return ObjectSpec(
        name=name,
        phrase=_phrase(kind, name, v),
        rgba=_numbers(kind, name, v, "rgba", 4, unit=True),
        mass=_number(kind, name, v, "mass"),
        split=_split(kind, name, v),
        mesh=_mesh_path(name, v["mesh"], base_dir) if "mesh" in v else None,
        scale=_number(kind, name, v, "scale", default=1.0),
        box=_numbers(kind, name, v, "box", 3) if "box" in v else None,
    )


def _container(name: str, v: dict, base_dir: str | Path | None = None) -> ContainerSpec:
    kind = "container"
    _fields(kind, name, v, _CONTAINER_FIELDS)
    shape = v.get("shape")
    if shape not in ("round", "rect"):
        raise TaskError(f"container {name!r}: shape must be 'round' or 'rect'")
    preposition = v.get("preposition", "in")
    if preposition not in ("in", "on"):
        raise TaskError(f"container {name!r}: preposition must be 'in' or 'on', got {preposition!r}")
    if shape == "round":
        radius, half_extents = _number(kind, name, v, "radius"), (0.0, 0.0)
    else:
        radius, half_extents = 0.0, _numbers(kind, name, v, "half_extents", 2)
    return ContainerSpec(
        name=name,
        phrase=_phrase(kind, name, v),
        preposition=preposition,
        shape=shape,
        wall_height=_number(kind, name, v, "wall_height", default=0.0, strict=False),
        success_height=_number(kind, name, v, "success_height"),
        rgba=_numbers(kind, name, v, "rgba", 4, unit=True),
        split=_split(kind, name, v),
        radius=radius,
        half_extents=half_extents,
    )


def _named(source: str) -> str:
    """A registry's source for messages: the bundled registry by that name."""
    return f"the bundled registry ({source})" if source == str(registry_path()) else source


def registry_path() -> Path:
    return Path(str(resources.files("lerobot_ariel.configs") / "tasks.yaml"))


@lru_cache(maxsize=1)
def default_registry() -> TaskRegistry:
    return TaskRegistry.from_file(registry_path())


def load_registry(path: str | Path | None = None) -> TaskRegistry:
    """The bundled registry extended by the user's YAML file at ``path`` (None or "": the bundled one alone).

    Raises :class:`TaskError` in one line naming the file and the entry to fix: a missing file, invalid
    YAML, a bad entry, or a name the bundled registry already has."""
    if path is None or str(path).strip() == "":
        return default_registry()
    return default_registry().extended(path)


__all__ = [
    "NUM_DISTRACTORS",
    "ContainerSpec",
    "ObjectSpec",
    "Task",
    "TaskError",
    "TaskRegistry",
    "default_registry",
    "load_registry",
]
