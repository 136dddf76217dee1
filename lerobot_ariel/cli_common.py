"""What every ``ariel-*`` command shares: LeRobot's flag style, parsed by draccus, with one-line errors.

Flags are dataclass fields, spelt as in LeRobot's own CLIs: ``--external_reset_every=10``,
``--dataset.root=data/prior`` (a nested dataclass), ``--with_images=false`` (booleans take a value),
``--dataset.roots='[a,b]'`` (a list), ``--directions='{TASK: forward}'`` (a dict); ``--config_path`` reads
them from a YAML or JSON file. ``--help`` lists every flag with its help (the field's comment).

Bad flags and bad values are one line, ``<prog>: error: <what is wrong>``, and exit status 2 (argparse's
convention), without draccus's usage block.

Bottom-level (it imports nothing of the package but its errors): the console scripts in ``scripts/`` and
``ariel-dataset`` in ``dataset_tools/`` both use it.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from draccus.argparsing import ArgumentParser
from draccus.utils import DecodingError, ParsingError

from .errors import ArielError


class UsageError(ArielError):
    """A bad flag or value: printed as ``<prog>: error: <message>``, exit status 2."""


@dataclass
class DatasetArgs:
    """A LeRobotDataset on disk."""

    root: Path | None = None  # the dataset's directory
    repo_id: str | None = None  # its repo id, user_or_org/name (none given: local/<the directory's name>)

    def check(self, flag: str = "dataset") -> Path:
        """The root, which must be given (``--<flag>.root``); fills in the default repo id."""
        if self.root is None:
            raise UsageError(f"--{flag}.root is required (the dataset's directory)")
        if self.repo_id is None:
            self.repo_id = f"local/{self.root.resolve().name}"
        return self.root


@dataclass
class DatasetListArgs:
    """Several LeRobotDatasets on disk."""

    roots: list[Path] = field(default_factory=list)  # their directories, in order: '[data/prior,data/demos]'


def at_least(minimum: int | float, **values: int | float) -> None:
    """``UsageError("--name must be at least <minimum>")`` for the first value below ``minimum``."""
    for name, value in values.items():
        if value < minimum:
            raise UsageError(f"--{name} must be at least {minimum}")


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _bool_fields(cls, prefix: str = "") -> set[str]:
    """Flag names (``with_images``, ``dataset.x``) of the boolean fields of a config class."""
    out = set()
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        t = hints.get(f.name, f.type)
        if t is bool:
            out.add(prefix + f.name)
        elif dataclasses.is_dataclass(t):
            out |= _bool_fields(t, f"{prefix}{f.name}.")
    return out


def _decoding_message(e: Exception) -> str:
    if isinstance(e, DecodingError):
        message = _one_line(e.message)
        return f"--{'.'.join(e.key_path)}: {message}" if e.key_path else message
    cause = e.__cause__ or e.__context__
    return _one_line(f"{e} ({cause})" if cause else e)


def _yaml_message(argv: list[str], e: Exception) -> str:
    """Which flag's value is not YAML (draccus reads every value as YAML), or, for a --config_path, why."""
    from draccus import cfgparsing

    problem = getattr(e, "problem", None) or _one_line(e)
    for i, arg in enumerate(argv):
        if not arg.startswith("--"):
            continue
        flag, eq, value = arg.partition("=")
        if not eq:
            if i + 1 >= len(argv) or argv[i + 1].startswith("--"):
                continue
            value = argv[i + 1]
        try:
            cfgparsing.parse_string(value)
        except yaml.YAMLError:
            return f"{flag}: cannot read {value!r} ({problem}); values are read as YAML, so quote it: '\"...\"'"
    return f"not readable as YAML: {problem}"


def parse[T](config_class: type[T], argv: Sequence[str] | None, prog: str, description: str | None = None) -> T:
    """The config ``argv`` gives (``sys.argv[1:]`` when None), checked by its ``validate()`` if it has one.
    Raises :class:`UsageError` for anything wrong; ``--help`` prints the flags (under ``prog``) and exits 0."""
    argv = list(sys.argv[1:] if argv is None else argv)
    nested = {name: t for name, t in typing.get_type_hints(config_class).items() if dataclasses.is_dataclass(t)}
    for arg in argv:
        name = arg[2:].split("=", 1)[0] if arg.startswith("--") else None
        if name in nested:  # draccus would read --dataset=X as a config file for the whole group
            parts = " and ".join(f"--{name}.{f.name}" for f in dataclasses.fields(nested[name]))
            raise UsageError(f"--{name} is a group of flags: give {parts}")
    description = description and description.replace("``", "")  # a module docstring, less its markup
    parser = ArgumentParser(config_class, prog=prog, description=description)

    def error(message: str):
        m = re.match(r"argument --([\w.]+): expected one argument", message)
        if m and m.group(1) in _bool_fields(config_class):
            message += f" (booleans take a value: --{m.group(1)}=true or --{m.group(1)}=false)"
        raise UsageError(message)

    parser.parser.error = error  # one line instead of argparse's usage block and exit
    for action in parser.parser._actions + [a for g in parser.parser._action_groups for a in g._group_actions]:
        if action.dest in nested:  # draccus's --<group>=<config file>, refused above: not in --help
            action.help = argparse.SUPPRESS
    try:
        cfg = parser.parse_args(argv)
    except (DecodingError, ParsingError) as e:
        raise UsageError(_decoding_message(e)) from None
    except OSError as e:  # --config_path that cannot be read
        raise UsageError(f"--config_path: {_one_line(e)}") from None
    except yaml.YAMLError as e:  # draccus reads every value as YAML
        raise UsageError(_yaml_message(argv, e)) from None
    validate = getattr(cfg, "validate", None)
    if validate is not None:
        validate()
    return cfg


def run[T](
    prog: str,
    config_class: type[T],
    command: Callable[[T], int | None],
    argv: Sequence[str] | None = None,
    description: str | None = None,
    errors: tuple[type[BaseException], ...] = (),
    usage_prog: str | None = None,
) -> int:
    """Parse ``argv`` into ``config_class`` and run ``command`` on it. A :class:`UsageError`, or one of
    ``errors`` (the command's own input errors), becomes ``<prog>: error: ...`` and exit status 2.
    ``usage_prog`` names the command in ``--help`` (a subcommand: ``ariel-dataset info``)."""
    try:
        cfg = parse(config_class, argv, usage_prog or prog, description)
        return command(cfg) or 0
    except (UsageError, *errors) as e:
        print(f"{prog}: error: {_one_line(e)}", file=sys.stderr)
        return 2


def task_names(text: str, registry, forward_only: bool = False) -> list[str]:
    """``--tasks``: a split (``train``, ``test``, ``all``) or comma-separated task names or descriptions.
    A split gives its tasks (its forward tasks with ``forward_only``); a list is resolved by the registry."""
    direction = "forward" if forward_only else None
    if text in ("train", "test"):
        return registry.names(split=text, direction=direction)
    if text == "all":
        return registry.names(direction=direction)
    names = [registry.get(t.strip()).name for t in str(text).split(",") if t.strip()]
    if not names:
        raise UsageError("--tasks is empty: give a split (train, test, all) or comma-separated tasks")
    return names
