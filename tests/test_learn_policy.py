"""The shipped learned method: VAE+PPO proposals aimed at their valleys' bottoms."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from fourpin import config
from fourpin.gqs import GraspScorer
from fourpin.learn import policy as policy_module
from fourpin.learn.action import object_in_grasp
from fourpin.learn.dataset import make_renderer, resolve, sample_view_poses
from fourpin.learn.policy import GraspPolicy
from fourpin.provenance import UntrustedFileError, file_sha256
from fourpin.random_objects import validation_set

pytestmark = pytest.mark.skipif(not resolve(config.load("learn")["ppo"]["out"]).is_file(),
                                reason="no shipped policy")


@pytest.fixture(scope="module")
def views() -> tuple[GraspPolicy, list, np.ndarray, list]:
    cfg = config.load("learn")
    polys = validation_set(8)
    poses = sample_view_poses(polys, np.arange(len(polys)), cfg["view"],
                              np.random.default_rng(3))
    render = make_renderer("model")
    return GraspPolicy.load(), polys, poses, [render(p, v) for p, v in zip(polys, poses,
                                                                          strict=True)]


def test_aimed_grasps_close_at_a_form_closure_valley_bottom(views) -> None:
    """Executed analytically on the true cross-section, an aimed grasp is already (to the
    camera's error) at the bottom of a form-closure valley: the squeeze barely moves it."""
    policy, polys, poses, images = views
    good = 0
    for poly, view, img in zip(polys, poses, images, strict=True):
        g = policy.plan(img)
        assert g.source == "aimed" and g.depth > 0
        assert g.params.q == policy.spec.ranges["q"][1]
        p = g.params
        x, _, gamma = object_in_grasp(view, g.grasp_in_view)
        sc = GraspScorer(poly)
        xs, gs = sc.settle(p.p1, p.p2, p.r, x, gamma)
        q, y = sc.close(p.p1, p.p2, p.r, xs, gs)
        ev = sc.evaluate(np.array([p.p1, p.p2, q, p.r]), (xs, y, gs))
        moved = np.hypot(xs - x, 0.02 * np.angle(np.exp(1j * (gs - gamma))))
        good += bool(ev.form_closure and moved < 1e-3)
    assert good >= len(polys) - 1


def test_plain_policy_and_the_aim_share_the_first_proposal(views) -> None:
    policy, _, _, images = views
    plain = policy.plan(images[0], aim=False)
    assert plain.source == "plain" and not plain.aimed and plain.depth == 0.0
    ob = policy.observer(images[0])
    np.testing.assert_allclose(policy.act(ob.image), policy.act(ob.image[None])[0])
    aimed = policy.plan(images[0])
    assert aimed.aimed and aimed.planning_time_s > 0
    assert aimed.to_json()["source"] == "aimed" and aimed.to_json()["depth"] == aimed.depth


def test_observe_gives_each_turn_as_one_call_would(views) -> None:
    policy, _, _, images = views
    obs = policy.observer.observe(images[1], (0.0, np.pi, 0.1))
    for t, ob in zip((0.0, np.pi, 0.1), obs, strict=True):
        one = policy.observer(images[1], t)
        np.testing.assert_array_equal(ob.image, one.image)
        np.testing.assert_allclose(ob.frame, one.frame)
        np.testing.assert_allclose(ob.support, one.support)


def test_shipped_policy_and_vae_match_their_recorded_hashes() -> None:
    src = resolve(config.load("learn")["ppo"]["out"])
    side = json.loads(src.with_suffix(".json").read_text())
    assert side["sha256"] == file_sha256(src)
    assert side["vae_sha256"] == file_sha256(resolve(side["vae"]))


def _copy(src, folder, **side_fields):
    """Copy the shipped policy and its sidecar (VAE path absolute) into ``folder``."""
    folder.mkdir()
    dst = folder / "policy.zip"
    shutil.copy(src, dst)
    side = json.loads(src.with_suffix(".json").read_text())
    side.update(vae=str(resolve(side["vae"])), **side_fields)
    dst.with_suffix(".json").write_text(json.dumps(side))
    return dst, side


def test_tampered_policy_refused_before_unpickling(tmp_path, monkeypatch) -> None:
    """One changed byte, or a sidecar with another hash, is refused with the file and both
    hashes named, before PPO.load unpickles anything; ``allow_untrusted`` loads it."""
    src = resolve(config.load("learn")["ppo"]["out"])
    flipped, side = _copy(src, tmp_path / "flipped")
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0x01
    flipped.write_bytes(bytes(data))
    relabelled, _ = _copy(src, tmp_path / "relabelled", sha256="0" * 64)
    bare = tmp_path / "bare.zip"                               # no sidecar: nothing recorded
    shutil.copy(src, bare)
    vae_swapped, _ = _copy(src, tmp_path / "vae", vae_sha256="1" * 64)

    def unpickled(*args, **kwargs):
        raise AssertionError("PPO.load ran on an untrusted file")
    with monkeypatch.context() as m:
        m.setattr(policy_module.PPO, "load", unpickled)
        for path, recorded, actual in ((flipped, side["sha256"], file_sha256(flipped)),
                                       (relabelled, "0" * 64, side["sha256"]),
                                       (bare, "no SHA-256 is recorded", side["sha256"])):
            with pytest.raises(UntrustedFileError) as e:
                GraspPolicy.load(path)
            msg = str(e.value)
            assert str(path) in msg and recorded in msg and actual in msg
            assert "--allow-untrusted" in msg
    with pytest.raises(UntrustedFileError, match=f"{side['vae']}: SHA-256 .* not the 1{{64}}"):
        GraspPolicy.load(vae_swapped)
    assert GraspPolicy.load(relabelled, allow_untrusted=True).model is not None
