"""All-or-nothing changes to a LeRobotDataset directory: a SIGKILL at any instant leaves the old or the new one.

LeRobot writes a dataset in place: ``info.json``, ``stats.json`` and ``tasks.parquet`` are rewritten, new
data and episode files appear, and a parquet file is unreadable until its writer is closed. A run killed
halfway through an append therefore leaves files the metadata does not account for (a torn data file
that LeRobot's loader then trips over) or metadata that does not match the data. Here a new version is
built beside the committed one, in ``<root>.txn`` (metadata copied, the data files hard-linked: LeRobot
only ever adds data files, it never rewrites one), and committed by writing ``<root>.commit``; the swap
that follows (``root -> <root>.old``, ``<root>.txn -> root``) is finished by whoever finds the marker,
the same run or the next one. Without the marker, ``<root>.txn`` is half-built and is removed.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """``path`` holds the old text or the new one, whenever the process dies, and survives a power cut."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


PARTIAL = ".partial"  # the suffix of a file atomic_write_npz is still writing: a reader drops it on recovery


def atomic_write_npz(path: Path, **arrays) -> None:
    """``path`` appears whole or not at all (a kill mid-write leaves ``<path>.partial``), on disk when this
    returns, power cut or not: one trajectory of ariel-collect's log or of ariel-finetune's pending trials."""
    tmp = path.with_name(path.name + PARTIAL)
    with open(tmp, "wb") as fh:  # a file object, so numpy does not append ".npz" to the name
        np.savez(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def fsync_tree(root: Path) -> None:
    """Flush what was written under ``root`` to disk (hard links to committed files already are)."""
    for dirpath, _, files in os.walk(root):
        for name in files:
            p = os.path.join(dirpath, name)
            if os.stat(p).st_nlink == 1:
                with open(p, "rb") as fh:
                    os.fsync(fh.fileno())
        fsync_dir(Path(dirpath))


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:  # a file system without hard links: a copy is slower, never wrong
        shutil.copy2(src, dst)


class DatasetTransaction:
    """Commit a new version of the dataset at ``root`` by building it beside the old one."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.staging = self.root.with_name(self.root.name + ".txn")
        self.retired = self.root.with_name(self.root.name + ".old")
        self.marker = self.root.with_name(self.root.name + ".commit")

    def committed(self) -> bool:
        return (self.root / "meta" / "info.json").exists()

    def recover(self) -> None:
        """Finish a commit that was cut short, or throw away a version that never was committed."""
        if self.marker.exists():
            self._swap()
            return
        self.marker.with_name(self.marker.name + ".tmp").unlink(missing_ok=True)  # killed writing the marker
        shutil.rmtree(self.staging, ignore_errors=True)
        shutil.rmtree(self.retired, ignore_errors=True)  # only ever made after the marker: a leftover
        if self.root.exists() and not self.committed() and not any(self.root.iterdir()):
            self.root.rmdir()

    @contextlib.contextmanager
    def new_version(self) -> Iterator[Path]:
        """Yield a directory holding a copy of the committed dataset (or nothing); commit it on a clean exit.

        The caller writes the new version there (``LeRobotDataset.resume(root=...)`` or ``.create``); an
        exception leaves the committed dataset as it was."""
        self.recover()
        if self.committed():
            self._stage_copy()
        try:
            yield self.staging
        except BaseException:
            shutil.rmtree(self.staging, ignore_errors=True)
            raise
        fsync_tree(self.staging)
        atomic_write_text(self.marker, json.dumps({"staging": self.staging.name}))  # the commit point
        self._swap()

    def _stage_copy(self) -> None:
        for dirpath, _, files in os.walk(self.root):
            rel = os.path.relpath(dirpath, self.root)
            os.makedirs(os.path.join(self.staging, rel), exist_ok=True)
            in_meta = rel == "meta" or rel.startswith("meta" + os.sep)
            for name in files:
                src, dst = os.path.join(dirpath, name), os.path.join(self.staging, rel, name)
                if in_meta:
                    shutil.copy2(src, dst)  # LeRobot rewrites these in place: a link would change the committed one
                else:
                    _link_or_copy(src, dst)

    def _swap(self) -> None:
        if self.staging.exists():
            if self.root.exists():
                shutil.rmtree(self.retired, ignore_errors=True)
                os.replace(self.root, self.retired)
            os.replace(self.staging, self.root)
            fsync_dir(self.root.parent)
        shutil.rmtree(self.retired, ignore_errors=True)
        self.marker.unlink(missing_ok=True)
        fsync_dir(self.root.parent)  # the marker must not come back after a power cut, beside a later .txn
