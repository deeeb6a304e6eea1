"""``fourpin table2``: the command line of :mod:`fourpin.evaluation.table2`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from fourpin import provenance
from fourpin.evaluation.table2.report import format_table
from fourpin.evaluation.table2.runner import run
from fourpin.executors import add_arguments as add_executor_arguments
from fourpin.methods import METHODS


def _cmd_table2(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else None
    journal = None if out is None else out.with_name(out.name + ".partial.jsonl")
    res = run(args.method, args.objects, args.trials, args.seed, args.force, args.workers,
              args.policy, not args.no_progress, tuple(args.beyond), journal,
              args.attempts, args.set, args.executor, args.address, args.allow_untrusted)
    res["command"] = provenance.command_line()
    if out is not None:
        out.write_text(json.dumps(res, indent=1))
        if res["objects"] == 100 and res["trials"] >= 5:  # the full table: no more resuming
            journal.unlink()
    if args.json:
        print(json.dumps(res))
    else:
        print(format_table(res))
    return 0


def register(subparsers: Any) -> None:
    """Add ``fourpin table2`` to the command line."""
    p = subparsers.add_parser("table2", help="physics Table 2: planner or policy on held-out "
                                             "objects, with and without 5 N, certified")
    p.add_argument("--method", choices=METHODS, required=True, help="grasp source")
    p.add_argument("--objects", type=int, default=100, help="objects of the set (1-1000, "
                                                            "default 100)")
    p.add_argument("--set", default="test",
                   help="object set: test (default), test2, test3, test4, test5, validation, "
                        "training, families (the held-out families in turn), "
                        "families_validation, families2, families3, families4 or family:NAME "
                        "(fourpin.random_objects.object_set)")
    p.add_argument("--trials", type=int, default=5, help="trials per object (default 5)")
    p.add_argument("--force", type=float, default=5.0, help="disturbance force, N (default 5)")
    p.add_argument("--beyond", type=float, nargs="+", default=(), metavar="F",
                   help="larger forces (N, increasing) applied after the 5 N push, for the "
                        "success-vs-disturbance curve")
    p.add_argument("--attempts", type=int, default=1,
                   help="closes per trial (default 1, the paper's protocol): after a close "
                        "on which not all four pins touch, open, look and plan again")
    p.add_argument("--seed", type=int, default=0, help="trial seed (default 0)")
    add_executor_arguments(p, "one object's trials")
    p.add_argument("--policy", help="policy zip for the policy methods (default "
                                    "models/policy.zip)")
    provenance.add_argument(p)
    p.add_argument("--out", help="also write the JSON object to this file; finished objects "
                                 "go to FILE.partial.jsonl as they finish and a rerun of "
                                 "the same command resumes from it")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_table2)

