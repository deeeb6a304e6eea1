"""Provenance: files' SHA-256, the command that ran, fingerprints, trusted loading.

What a result records so that it can be compared later: the SHA-256 of the files it
depends on (:func:`file_sha256`), the exact command (:func:`command_line`) and a short
:func:`fingerprint` of the settings its numbers depend on (``fourpin table2``'s journal
refuses to mix trials of other settings by it).

A policy zip holds pickles, and unpickling runs whatever code the file names, so a model
file is read only when its SHA-256 equals the one recorded when it was written (for the
learned policy: the ``sha256`` and ``vae_sha256`` of its sidecar ``<policy>.json``,
:func:`fourpin.learn.policy.write_sidecar`). ``allow_untrusted=True`` (the command line's
``--allow-untrusted``) loads a file without a matching record: only for files whose
origin you trust.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import sys
from pathlib import Path
from typing import Any


class UntrustedFileError(ValueError):
    """A file whose SHA-256 is not the recorded one, or that has no recorded SHA-256."""


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def command_line(program: str = "fourpin", argv: list[str] | None = None) -> str:
    """The command that is running, as typed, for a result's record: ``program`` (how it
    was started, e.g. ``"python bench/bench_graph.py"``) and the arguments of ``argv``
    (default ``sys.argv``; its first item, the executable, is replaced by ``program``),
    each quoted for a POSIX shell where it needs to be."""
    args = sys.argv if argv is None else argv
    return " ".join([program, *map(shlex.quote, args[1:])])


def fingerprint(*parts: Any) -> str:
    """Short SHA-256 (16 hex digits) of ``parts`` in turn: a ``str`` as its UTF-8 text
    (e.g. a file's SHA-256), anything else as its JSON with sorted keys (configs, lists
    of names). Equal parts give equal fingerprints, on any machine and Python."""
    h = hashlib.sha256()
    for part in parts:
        h.update((part if isinstance(part, str) else json.dumps(part, sort_keys=True)).encode())
    return h.hexdigest()[:16]


def add_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--allow-untrusted`` to a command that loads a policy."""
    parser.add_argument("--allow-untrusted", action="store_true",
                        help="load a policy (a pickle: it runs code) whose SHA-256 is not "
                             "the one recorded in its sidecar; only a file you trust")


def read_trusted(path: str | Path, recorded: str | None, record: str | Path,
                 allow_untrusted: bool = False) -> bytes:
    """The bytes of ``path``, once their SHA-256 equals ``recorded`` (hex; from ``record``).

    Read once, so the bytes checked are the bytes a caller then loads. Raises
    UntrustedFileError naming the file, ``record`` and both hashes on a mismatch or when
    nothing is recorded (None), unless ``allow_untrusted``.
    """
    data = Path(path).read_bytes()
    actual = hashlib.sha256(data).hexdigest()
    if actual == recorded or allow_untrusted:
        return data
    how = "--allow-untrusted (allow_untrusted=True) loads it anyway, if you trust its origin"
    if recorded is None:
        raise UntrustedFileError(f"{path}: no SHA-256 is recorded for it in {record} "
                                 f"(its SHA-256 is {actual}); refusing to load it: {how}")
    raise UntrustedFileError(f"{path}: SHA-256 {actual} is not the {recorded} recorded in "
                             f"{record} (changed or replaced since); refusing to load it: "
                             f"{how}")
