"""``fourpin dataset | train-vae | train-policy | distill-policy | evaluate-policy |
compare-policies``."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import yaml

from fourpin import config, provenance
from fourpin.executors import add_arguments as add_executor_arguments


def load_config(path: str | None) -> dict[str, Any]:
    """The learning config: ``path`` if given, else config/learn.yaml."""
    if path is None:
        return config.load("learn")
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file not found: {p}")
    return yaml.safe_load(p.read_text())


def _dataset(args: argparse.Namespace) -> int:
    from fourpin.learn.dataset import generate

    cfg = load_config(args.config)
    if args.n_images is not None:
        cfg["pool" if args.pool else "dataset"]["n_images"] = args.n_images
    t0 = time.monotonic()
    path = generate(cfg, overwrite=args.overwrite, pool=args.pool, workers=args.workers,
                    executor=args.executor, address=args.address)
    print(json.dumps({"path": str(path), "n_images": cfg["pool" if args.pool else "dataset"][
                          "n_images"],
                      "wall_s": time.monotonic() - t0}))
    return 0


def _train_vae(args: argparse.Namespace) -> int:
    from fourpin.learn import vae
    from fourpin.learn.dataset import Dataset, resolve

    cfg = load_config(args.config)
    if args.epochs is not None:
        cfg["vae"]["epochs"] = args.epochs
    meta = vae.train(cfg)
    model, _ = vae.load(resolve(cfg["vae"]["path"]))
    png = resolve(cfg["vae"]["path"]).with_suffix(".png")
    ds = Dataset.open(cfg["dataset"]["path"])
    vae.reconstruction_png(model, ds.images[-8:], png)
    print(json.dumps({"path": str(resolve(cfg["vae"]["path"])), "val_mse": meta["val_mse"],
                      "wall_s": meta["wall_s"], "reconstructions": str(png)}))
    return 0


def _train_policy(args: argparse.Namespace) -> int:
    from fourpin.learn.dataset import resolve
    from fourpin.learn.policy import write_sidecar
    from fourpin.learn.train import plot_curve, train

    cfg = load_config(args.config)
    model = train(cfg, args.episodes, allow_untrusted=args.allow_untrusted)
    out = resolve(cfg["ppo"]["out"])
    write_sidecar(out, cfg)
    run_dir = resolve(cfg["ppo"]["run_dir"])
    png = out.with_name(out.stem + "_curve.png")
    plot_curve(run_dir / "progress.csv", png)
    best = run_dir / "best.json"
    print(json.dumps({"path": str(out), "episodes": int(model.num_timesteps),
                      "wall_s": float(getattr(model, "wall_s", 0.0)), "curve": str(png),
                      "best": json.loads(best.read_text()) if best.is_file() else None}))
    return 0


def _distill_policy(args: argparse.Namespace) -> int:
    from fourpin.learn.distill import distill

    cfg = load_config(args.config)
    log = distill(cfg, args.policy, args.out, args.objects, args.workers, args.executor,
                  args.address, progress=not args.no_progress,
                  allow_untrusted=args.allow_untrusted)
    last = log["history"][-1]
    print(json.dumps({k: log[k] for k in ("policy_in_sha256", "policy_out_sha256", "views",
                                          "local_targets", "wall_s")}
                     | {"val_loss": [log["history"][0]["val_loss"], last["val_loss"]]}))
    return 0


def _evaluate_policy(args: argparse.Namespace) -> int:
    from fourpin.learn.evaluate import evaluate
    from fourpin.learn.policy import GraspPolicy

    cfg = load_config(args.config)
    policy = GraspPolicy.load(args.policy, cfg, allow_untrusted=args.allow_untrusted)
    res = evaluate(cfg, policy, args.objects, args.poses, progress=not args.json,
                   planner=args.planner, physical=args.physical)
    print(json.dumps(res, indent=None if args.json else 1))
    return 0


def _compare_policies(args: argparse.Namespace) -> int:
    import numpy as np

    from fourpin.learn.policy import GraspPolicy
    from fourpin.learn.validation import Validator

    cfg = load_config(args.config)
    policies = {p: GraspPolicy.load(p, cfg, allow_untrusted=args.allow_untrusted)
                for p in args.policies}
    vaes = {json.loads(Path(p).with_suffix(".json").read_text())["vae"] for p in policies}
    if len(vaes) != 1:
        raise ValueError(f"compare-policies needs policies of one VAE, got {sorted(vaes)}")
    t0 = time.monotonic()
    val = Validator(cfg, next(iter(policies.values())).encoder, args.objects, 1, args.skip,
                    args.seed)
    res: dict[str, Any] = {p: val.success(g.model.policy) for p, g in policies.items()}
    res["prior"] = val.success_of(np.zeros((len(val), 6)))
    val.close()
    print(json.dumps({"objects": args.objects, "skip": args.skip, "seed": args.seed,
                      "success_rate": res, "wall_s": time.monotonic() - t0}))
    return 0


def register(subparsers: Any) -> None:
    """Add the learning sub-commands to the ``fourpin`` argument parser."""
    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--config", help="learning config YAML (default config/learn.yaml)")

    p = subparsers.add_parser("dataset", help="render the top-view image dataset")
    common(p)
    p.add_argument("--n-images", type=int, help="override dataset.n_images")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument("--pool", action="store_true",
                   help="render the PPO env's pool (config section pool) instead")
    add_executor_arguments(p, "a chunk of images")
    p.set_defaults(func=_dataset)

    p = subparsers.add_parser("train-vae", help="train the VAE (resumes from its checkpoint)")
    common(p)
    p.add_argument("--epochs", type=int, help="override vae.epochs")
    p.set_defaults(func=_train_vae)

    p = subparsers.add_parser("train-policy", help="train PPO (resumes from its checkpoint)")
    common(p)
    p.add_argument("--episodes", type=int, help="override ppo.total_episodes")
    provenance.add_argument(p)   # the checkpoint a run resumes from is unpickled
    p.set_defaults(func=_train_policy)

    p = subparsers.add_parser(
        "distill-policy", help="teach the learned method's aimed grasps back to the actor "
        "(one round of expert iteration; config distill)")
    common(p)
    p.add_argument("--policy", help="policy zip to start from (default ppo.out)")
    provenance.add_argument(p)
    p.add_argument("--out", required=True,
                   help="where the distilled policy goes (the same path as --policy "
                        "replaces it)")
    p.add_argument("--objects", type=int, help="override distill.objects")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_executor_arguments(p, "a chunk of views")
    p.set_defaults(func=_distill_policy)

    p = subparsers.add_parser("evaluate-policy",
                              help="analytic success of the policy on held-out objects")
    common(p)
    p.add_argument("--policy", help="policy zip (default ppo.out)")
    provenance.add_argument(p)
    p.add_argument("--objects", type=int, default=100, help="held-out objects (default 100)")
    p.add_argument("--poses", type=int, help="view poses per object (default from config)")
    p.add_argument("--planner", action="store_true",
                   help="also run the synthetic planner on the objects (its success, time)")
    p.add_argument("--physical", action="store_true",
                   help="also close the policy's and the prior's grasps on the PyBullet rig "
                        "(success: all four pins touch)")
    p.add_argument("--json", action="store_true", help="print one JSON object only")
    p.set_defaults(func=_evaluate_policy)

    p = subparsers.add_parser(
        "compare-policies", help="success of policies (and the action prior) on unseen "
        "training-distribution objects, one view each, executed as config env.execution "
        "says (model selection; JSON)")
    common(p)
    p.add_argument("policies", nargs="+", help="policy zips (each with its .json sidecar)")
    provenance.add_argument(p)
    p.add_argument("--objects", type=int, default=1000, help="objects (default 1000)")
    p.add_argument("--skip", type=int, default=300000,
                   help="training objects skipped, beyond every pool (default 300000)")
    p.add_argument("--seed", type=int, default=11, help="view-pose seed (default 11)")
    p.set_defaults(func=_compare_policies)
