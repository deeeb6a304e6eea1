"""Run every ``bench/bench_<name>.py`` and print one JSON object ``{name: result}``.

Each benchmark runs in its own process (its last stdout line is its JSON result; a
failure is recorded as ``{"error": ...}``), so ROS or physics set-up cannot leak into
the others. ``--only NAME ...`` selects benchmarks; ``--timeout`` bounds each (s).
Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from tqdm import tqdm

_HERE = Path(__file__).resolve().parent


def _run(path: Path, timeout: float) -> dict:
    """Run one benchmark script; its last stdout line parsed as JSON."""
    try:
        res = subprocess.run([sys.executable, str(path)], capture_output=True, text=True,
                             timeout=timeout, cwd=_HERE.parent, check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    lines = res.stdout.strip().splitlines()
    if res.returncode != 0 or not lines:
        tail = (res.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"exit status {res.returncode}: {tail}"}
    try:
        return json.loads(lines[-1])
    except json.JSONDecodeError:
        return {"error": f"not JSON: {lines[-1][:200]}"}


def main(argv: list[str] | None = None) -> int:
    """Run the selected benchmarks and print their results as one JSON object."""
    ap = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="e.g. core ros")
    ap.add_argument("--timeout", type=float, default=1800.0, help="per benchmark (s)")
    args = ap.parse_args(argv)
    scripts = {p.stem.removeprefix("bench_"): p for p in sorted(_HERE.glob("bench_*.py"))}
    names = args.only or list(scripts)
    unknown = [n for n in names if n not in scripts]
    if unknown:
        print(f"unknown benchmark(s) {unknown}; known: {sorted(scripts)}", file=sys.stderr)
        return 2
    out = {}
    for name in tqdm(names, desc="bench", file=sys.stderr):
        out[name] = _run(scripts[name], args.timeout)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
