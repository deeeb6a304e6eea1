"""Table 2's journal: finished objects on disk, so that a killed run resumes.

A :class:`Journal` is an append-only JSON-lines file (``<out>.partial.jsonl`` of
``fourpin table2 --out``). Its first line holds the run's settings, among them the
:func:`fingerprint` of what the trials' outcomes depend on besides the arguments, so a
journal never mixes trials of a retrained policy, of other physics or of another record
layout.
"""

from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from fourpin import provenance
from fourpin.methods import POLICY_METHODS
from fourpin.sequence import Trial


def trial_from_json(d: dict[str, Any]) -> Trial:
    """A :class:`~fourpin.sequence.Trial` back from its ``asdict`` JSON."""
    d = dict(d, drift=tuple(map(tuple, d["drift"])),
             certify_drift=tuple(map(tuple, d["certify_drift"])))
    return Trial(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def policy_sha256(policy_path: str | None = None) -> str | None:
    """SHA-256 (hex) of the policy file (default ``ppo.out`` of config/learn.yaml), or
    None when it does not exist."""
    from fourpin import config
    from fourpin.learn.dataset import resolve

    path = resolve(policy_path or config.load("learn")["ppo"]["out"])
    return provenance.file_sha256(path) if path.is_file() else None


def fingerprint(method: str, policy_path: str | None = None) -> str:
    """Short SHA-256 (:func:`fourpin.provenance.fingerprint`) of what the trials' outcomes
    depend on besides the arguments: the sim, gripper and planner configs, the trial
    record's fields and, for the policy methods, the aim settings and the policy's weights."""
    from fourpin import config

    parts: list[Any] = [[config.load("sim"), config.load("gripper"), config.load("planner"),
                         [f.name for f in fields(Trial)]]]
    if method in POLICY_METHODS:
        parts.append(config.load("learn").get("aim"))
        digest = policy_sha256(policy_path)
        if digest is not None:
            parts.append(digest)
    return provenance.fingerprint(*parts)


class Journal:
    """Append-only JSON-lines record of finished objects, so a killed run can resume.

    Line 1 is the run's settings (all but the object and trial counts); every later line
    ``{"object": i, "trials": [...]}`` (a later line for the same object replaces an
    earlier one). Reopening with other settings raises ValueError.
    """

    def __init__(self, path: Path, settings: dict[str, Any]) -> None:
        """Open ``path``, reading the objects a previous run with ``settings`` finished."""
        self.path = path
        self.done: dict[int, list[Trial]] = {}
        if path.is_file() and path.stat().st_size:
            lines = path.read_text().splitlines()
            if json.loads(lines[0]) != settings:
                raise ValueError(f"{path} holds a run with other settings "
                                 f"({lines[0]}); delete it or change --out")
            for line in lines[1:]:
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:   # a line cut short by the kill
                    continue
                self.done[int(rec["object"])] = [trial_from_json(t) for t in rec["trials"]]
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(settings) + "\n")

    def add(self, index: int, trials: list[Trial]) -> None:
        """Record the trials of object ``index``."""
        self.done[index] = trials
        with self.path.open("a") as f:
            f.write(json.dumps({"object": index, "trials": [asdict(t) for t in trials]})
                    + "\n")
