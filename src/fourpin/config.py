"""Project configuration: the one place that locates and parses ``config/*.yaml``.

Every range, frame constant and pin radius is read from ``config/`` through this
module so the core, the simulator, the learner and the ROS nodes agree.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import Any

import yaml

_DEFAULT_DIR = Path(__file__).resolve().parents[2] / "config"


def config_dir() -> Path:
    """Return the configuration folder (``$FOURPIN_CONFIG_DIR`` or the repository's ``config/``)."""
    return Path(os.environ.get("FOURPIN_CONFIG_DIR", _DEFAULT_DIR))


@functools.cache
def load(name: str) -> dict[str, Any]:
    """Parse ``config/<name>.yaml`` (cached); raise FileNotFoundError with the path tried."""
    path = config_dir() / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"fourpin config '{name}' not found at {path}")
    with path.open() as f:
        return yaml.safe_load(f)


def repo_root() -> Path:
    """Return the repository root (the parent of ``config/``)."""
    return config_dir().parent
