"""The convolutional VAE: sizes, loss, save/load, the dataset layout and the shipped model."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from fourpin import config
from fourpin.learn import dataset, vae
from fourpin.random_objects import test_set
from fourpin.vision.camera import CameraModel


@pytest.mark.parametrize("size", [16, 64, 256])
def test_shapes_for_configurable_input(size: int) -> None:
    model = vae.ConvVAE(vae.VAEConfig(size, 128))
    x = torch.rand(2, 3, size, size)
    logits, mu, logvar = model(x)
    assert logits.shape == x.shape and mu.shape == logvar.shape == (2, 128)


def test_bad_config_is_refused() -> None:
    with pytest.raises(ValueError, match="power of two"):
        vae.VAEConfig(48)
    with pytest.raises(ValueError, match="uint8"):
        vae.to_tensor(np.zeros((8, 8, 3), np.float32))


@pytest.mark.training
def test_training_steps_reduce_the_loss() -> None:
    torch.manual_seed(0)
    model = vae.ConvVAE(vae.VAEConfig(16, 8))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    x = (torch.rand(16, 3, 16, 16) > 0.5).float()
    losses = []
    for _ in range(30):
        logits, mu, logvar = model(x)
        loss = vae.vae_loss(logits, x, mu, logvar, beta=1.0)[0]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0]


def test_save_load_round_trip(tmp_path) -> None:
    model = vae.ConvVAE(vae.VAEConfig(16, 4)).eval()
    vae.save(model, tmp_path / "m.pt", {"note": np.float64(1.5)})
    loaded, extra = vae.load(tmp_path / "m.pt")
    img = np.random.default_rng(0).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    np.testing.assert_allclose(vae.Encoder(loaded)(img), vae.Encoder(model)(img))
    assert extra == {"note": 1.5}


@pytest.mark.training
def test_training_resumes_from_its_checkpoint(tmp_path) -> None:
    """The per-epoch checkpoint (weights, optimizer, history) loads with weights_only=True
    (no unpickled code), and a rerun with more epochs continues from it."""
    c = copy.deepcopy(config.load("learn"))
    c["dataset"].update(path=str(tmp_path / "d.npy"), n_images=8, n_objects=2, image_size=16)
    c["vae"].update(path=str(tmp_path / "vae.pt"), run_dir=str(tmp_path / "run"), epochs=1,
                    image_size=16, latent_dim=4, base_channels=4, max_channels=8, batch_size=4)
    dataset.generate(c, progress=False)
    first = vae.train(c, progress=False)
    c["vae"]["epochs"] = 2
    second = vae.train(c, progress=False)
    assert [h["epoch"] for h in second["history"]] == [1, 2]
    assert second["history"][0] == first["history"][0]


def test_dataset_layout_and_object_position(tmp_path) -> None:
    c = copy.deepcopy(config.load("learn"))
    c["dataset"].update(path=str(tmp_path / "d.npy"), n_images=6, n_objects=3, image_size=64,
                        canonical=False)
    ds = dataset.Dataset.open(dataset.generate(c, progress=False))
    assert ds.images.shape == (6, 64, 64, 3) and ds.images.dtype == np.uint8
    assert set(ds.object_ids.tolist()) == {0, 1, 2}
    assert ds.frames.shape == (6, 3) and ds.supports.shape == (6, 72)
    cam = CameraModel.from_config()
    for img, pose in zip(ds.images, ds.view_poses, strict=True):
        dark = img.mean(axis=2) < 128          # the object is dark on a light table
        v, u = np.nonzero(dark)
        # the image's dark blob sits where the camera projects the object's centroid
        c_px = (cam.project(pose[None, :2])[0] + 0.5) * 64 / cam.width - 0.5  # pixel centres
        assert np.hypot(u.mean() - c_px[0], v.mean() - c_px[1]) < 2.0


def test_shipped_vae_loads_and_encodes() -> None:
    path = dataset.resolve(config.load("learn")["vae"]["path"])
    model, meta = vae.load(path)
    enc = vae.Encoder(model)
    render, observe = dataset.make_renderer("model"), dataset.make_observer(config.load("learn"))
    polys = test_set(2)
    imgs = np.stack([observe(render(polys[0], np.zeros(3))).image,
                     observe(render(polys[1], np.array([0.01, 0, 1.0]))).image])
    z = enc(imgs)
    assert z.shape == (2, 128) and np.isfinite(z).all()
    assert np.linalg.norm(z[0] - z[1]) > 1e-3
    x = vae.to_tensor(imgs)
    with torch.no_grad():
        rec = torch.sigmoid(model.decode_logits(torch.from_numpy(z)))
    assert float(((rec - x) ** 2).mean()) < 0.02
    assert meta["val_mse"] < 0.02
