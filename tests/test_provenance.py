"""fourpin.provenance: file SHA-256, the command line and fingerprints, in one place."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

from fourpin import provenance


def test_file_sha256_is_hashlibs(tmp_path: Path) -> None:
    f = tmp_path / "x.bin"
    f.write_bytes(b"fourpin\x00")
    assert provenance.file_sha256(f) == hashlib.sha256(b"fourpin\x00").hexdigest()


def test_command_line_quotes_what_a_shell_would_split(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["/venv/bin/fourpin", "table2", "--set", "family:bar",
                                      "--out", "a b.json"])
    assert provenance.command_line() == "fourpin table2 --set family:bar --out 'a b.json'"
    assert provenance.command_line("python bench/x.py", ["x.py", "--count", "2"]) == \
        "python bench/x.py --count 2"


def test_fingerprint_hashes_json_and_text_in_turn() -> None:
    cfg = {"b": 1, "a": [0.5, None]}
    expected = hashlib.sha256(json.dumps(cfg, sort_keys=True).encode() + b"abc")
    assert provenance.fingerprint(cfg, "abc") == expected.hexdigest()[:16]
    assert provenance.fingerprint({"a": [0.5, None], "b": 1}, "abc") == \
        provenance.fingerprint(cfg, "abc")                 # key order does not matter
    assert provenance.fingerprint(cfg) != provenance.fingerprint(cfg, "abc")
    assert len(provenance.fingerprint()) == 16
