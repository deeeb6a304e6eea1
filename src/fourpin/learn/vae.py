"""Convolutional variational auto-encoder: top-view image -> latent (paper Sec. 4.3).

Images are uint8 (H, W, 3) RGB with H = W a power of two >= 16; the network works on
float tensors in [0, 1], channels first. The encoder halves the resolution with each
strided convolution down to 4x4, so one class serves the CPU default (64x64) and the
paper's 256x256x3 input. Loss = per-image summed binary cross-entropy + beta * KL.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm


@dataclass(frozen=True)
class VAEConfig:
    """Architecture of the VAE: square input size (px), latent size, channel widths."""

    image_size: int = 64
    latent_dim: int = 128
    base_channels: int = 16
    max_channels: int = 128

    def __post_init__(self) -> None:
        n = self.image_size
        if n < 16 or n & (n - 1):
            raise ValueError(f"image_size must be a power of two >= 16, got {n}")
        if self.latent_dim < 1:
            raise ValueError(f"latent_dim must be positive, got {self.latent_dim}")

    @property
    def channels(self) -> list[int]:
        """Output channels of each strided convolution (one per halving down to 4x4)."""
        n_down = int(math.log2(self.image_size // 4))
        return [min(self.base_channels * 2**i, self.max_channels) for i in range(n_down)]


class ConvVAE(nn.Module):
    """Convolutional VAE; ``encode`` gives (mu, logvar) of the diagonal Gaussian posterior."""

    def __init__(self, cfg: VAEConfig) -> None:
        super().__init__()
        self.cfg = cfg
        chans = cfg.channels
        enc: list[nn.Module] = []
        c_in = 3
        for c in chans:
            enc += [nn.Conv2d(c_in, c, 4, stride=2, padding=1), nn.LeakyReLU(0.2)]
            c_in = c
        self.encoder = nn.Sequential(*enc, nn.Flatten())
        flat = chans[-1] * 16
        self.fc_mu = nn.Linear(flat, cfg.latent_dim)
        self.fc_logvar = nn.Linear(flat, cfg.latent_dim)
        self.fc_dec = nn.Linear(cfg.latent_dim, flat)
        dec: list[nn.Module] = []
        rev = chans[::-1]
        for c_a, c_b in zip(rev, rev[1:] + [3], strict=True):
            dec += [nn.ConvTranspose2d(c_a, c_b, 4, stride=2, padding=1), nn.LeakyReLU(0.2)]
        dec[-1] = nn.Identity()  # logits out of the last layer
        self.decoder = nn.Sequential(*dec)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Map images (B, 3, H, W) in [0, 1] to the posterior's (mu, logvar), each (B, latent)."""
        h = self.encoder(x)
        return self.fc_mu(h), self.fc_logvar(h).clamp(-20.0, 10.0)

    def decode_logits(self, z: torch.Tensor) -> torch.Tensor:
        """Map latents (B, latent) to per-pixel logits (B, 3, H, W)."""
        c = self.cfg.channels[-1]
        return self.decoder(self.fc_dec(z).view(-1, c, 4, 4))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Reparameterised pass: return (logits, mu, logvar)."""
        mu, logvar = self.encode(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if self.training else mu
        return self.decode_logits(z), mu, logvar


def vae_loss(logits: torch.Tensor, x: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor,
             beta: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Return (total, reconstruction, KL), each the mean over the batch of per-image sums."""
    rec = F.binary_cross_entropy_with_logits(logits, x, reduction="sum") / x.shape[0]
    kl = -0.5 * torch.sum(1 + logvar - mu.pow(2) - logvar.exp()) / x.shape[0]
    return rec + beta * kl, rec, kl


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 images (B, H, W, 3) or (H, W, 3) -> float tensor (B, 3, H, W) in [0, 1]."""
    a = np.asarray(images)
    if a.dtype != np.uint8 or a.shape[-1] != 3 or a.ndim not in (3, 4):
        raise ValueError(f"expected uint8 RGB images (..., H, W, 3), got {a.dtype} {a.shape}")
    if a.ndim == 3:
        a = a[None]
    if not (a.flags.writeable and a.flags.c_contiguous):  # e.g. a read-only memmap slice
        a = a.copy()
    return torch.from_numpy(a).permute(0, 3, 1, 2).float().div_(255.0)


class Encoder:
    """Frozen encoder for inference: uint8 images -> posterior mean latents (float32)."""

    def __init__(self, model: ConvVAE) -> None:
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @property
    def image_size(self) -> int:
        """Square input size (px) the encoder expects."""
        return self.model.cfg.image_size

    @property
    def latent_dim(self) -> int:
        """Size of the latent vector."""
        return self.model.cfg.latent_dim

    @torch.no_grad()
    def __call__(self, images: np.ndarray) -> np.ndarray:
        """Encode (B, H, W, 3) or (H, W, 3) uint8 images to (B, latent) or (latent,) means."""
        single = np.asarray(images).ndim == 3
        n = self.image_size
        if np.asarray(images).shape[-3:-1] != (n, n):
            raise ValueError(f"encoder expects {n}x{n} images, got {np.asarray(images).shape}")
        mu, _ = self.model.encode(to_tensor(images))
        out = mu.numpy().astype(np.float32)
        return out[0] if single else out


def save(model: ConvVAE, path: str | Path, extra: dict | None = None) -> None:
    """Write the weights, architecture and ``extra`` metadata atomically to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"config": asdict(model.cfg), "state_dict": model.state_dict(),
                "extra": json.dumps(extra or {}, default=float)}, tmp)
    tmp.replace(path)


def load(path: str | Path) -> tuple[ConvVAE, dict]:
    """Load a VAE written by :func:`save`; return (model in eval mode, extra metadata)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no VAE checkpoint at {path}")
    blob = torch.load(path, map_location="cpu", weights_only=True)
    model = ConvVAE(VAEConfig(**blob["config"]))
    model.load_state_dict(blob["state_dict"])
    return model.eval(), json.loads(blob.get("extra", "{}"))


def train(cfg: dict[str, Any], progress: bool = True) -> dict[str, Any]:
    """Train the VAE of ``cfg['vae']`` on ``cfg['dataset']``; resumable per epoch.

    Each epoch ends with an atomic checkpoint (weights, optimizer, epoch, history) at
    ``<vae.run_dir>/<name of vae.path>.ckpt``; rerunning continues from it. The final
    model goes to ``vae.path`` with its metadata (config, per-epoch losses, validation
    per-pixel MSE in [0, 1]^2 units, wall time). Returns that metadata.
    """
    from fourpin.learn.dataset import Dataset, resolve

    v = cfg["vae"]
    torch.set_num_threads(int(v.get("threads", 2)))
    ds = Dataset.open(cfg["dataset"]["path"])
    vcfg = VAEConfig(int(v["image_size"]), int(v["latent_dim"]), int(v["base_channels"]),
                     int(v["max_channels"]))
    if ds.images.shape[1] != vcfg.image_size:
        raise ValueError(f"dataset images are {ds.images.shape[1]} px but vae.image_size is "
                         f"{vcfg.image_size}")
    rng = np.random.default_rng(int(v["seed"]))
    torch.manual_seed(int(v["seed"]))
    order = rng.permutation(len(ds))
    n_val = max(1, int(round(float(v["val_fraction"]) * len(ds))))
    val_idx, train_idx = np.sort(order[:n_val]), order[n_val:]
    model = ConvVAE(vcfg)
    opt = torch.optim.Adam(model.parameters(), lr=float(v["lr"]))
    out = resolve(v["path"])
    ckpt = resolve(v["run_dir"]) / (out.name + ".ckpt")
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    state: dict[str, Any] = {"epoch": 0, "history": [], "wall_s": 0.0}
    if ckpt.is_file():
        # tensors, numbers and containers only: no unpickled code (as in load)
        blob = torch.load(ckpt, map_location="cpu", weights_only=True)
        model.load_state_dict(blob["model"])
        opt.load_state_dict(blob["optimizer"])
        state = blob["state"]
    beta, bs, epochs = float(v["beta"]), int(v["batch_size"]), int(v["epochs"])
    for epoch in range(state["epoch"], epochs):
        t0 = time.monotonic()
        model.train()
        perm = rng.permutation(train_idx)
        sums = np.zeros(2)
        bar = tqdm(range(0, len(perm), bs), desc=f"vae epoch {epoch + 1}/{epochs}",
                   unit="batch", disable=not progress)
        for k in bar:
            x = to_tensor(ds.images[np.sort(perm[k:k + bs])])
            logits, mu, logvar = model(x)
            loss, rec, kl = vae_loss(logits, x, mu, logvar, beta)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sums += np.array([rec.item(), kl.item()]) * len(x)
            bar.set_postfix(rec=f"{rec.item():.1f}", kl=f"{kl.item():.1f}")
        val_mse = evaluate_mse(model, ds.images, val_idx, bs)
        state["wall_s"] += time.monotonic() - t0
        state["epoch"] = epoch + 1
        state["history"].append({"epoch": epoch + 1, "train_rec": float(sums[0] / len(perm)),
                                 "train_kl": float(sums[1] / len(perm)), "val_mse": val_mse,
                                 "wall_s": state["wall_s"]})
        tqdm.write(json.dumps(state["history"][-1]))
        tmp = Path(str(ckpt) + ".tmp")
        torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                    "state": state}, tmp)
        os.replace(tmp, ckpt)
    meta = {"config": v, "dataset": str(cfg["dataset"]["path"]), "n_train": len(train_idx),
            "n_val": n_val, "history": state["history"], "wall_s": state["wall_s"],
            "val_mse": state["history"][-1]["val_mse"] if state["history"] else None}
    save(model, out, meta)
    return meta


@torch.no_grad()
def evaluate_mse(model: ConvVAE, images: np.ndarray, idx: np.ndarray, bs: int = 256) -> float:
    """Mean per-pixel squared error (intensities in [0, 1]) of the posterior-mean reconstruction."""
    model.eval()
    se = 0.0
    for k in range(0, len(idx), bs):
        x = to_tensor(images[idx[k:k + bs]])
        se += float(((torch.sigmoid(model.decode_logits(model.encode(x)[0])) - x) ** 2).sum())
    return se / (len(idx) * images[0].size)


@torch.no_grad()
def reconstruction_png(model: ConvVAE, images: np.ndarray, path: str | Path) -> None:
    """Save a picture of ``images`` (top row) above their reconstructions (bottom row)."""
    import cv2

    model.eval()
    x = to_tensor(images)
    rec = torch.sigmoid(model.decode_logits(model.encode(x)[0]))
    rec = (rec.permute(0, 2, 3, 1).numpy() * 255).round().astype(np.uint8)
    grid = np.concatenate([np.concatenate(list(images), axis=1),
                           np.concatenate(list(rec), axis=1)], axis=0)
    cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))
