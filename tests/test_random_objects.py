"""Tests of fourpin.random_objects: seeded, valid, varied, disjoint sets."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import shapely
import yaml

from fourpin import config
from fourpin import polygon as P
from fourpin import random_objects as R


def _start(name: str) -> int:
    """The first seed of a mixed set, as config/objects.yaml gives it."""
    return int(config.load("objects")["sets"][name]["seed_start"])


@pytest.fixture(scope="module")
def objects() -> list[np.ndarray]:
    return R.test_set(100)


def test_hundred_objects_valid_centred_and_sized(objects):
    cfg = config.load("objects")["random"]
    lo, hi = cfg["size"]
    for v in objects:
        np.testing.assert_array_equal(P.as_polygon(v), v)
        assert P.area(v) > 0
        np.testing.assert_allclose(P.centroid(v), 0.0, atol=1e-12)
        assert 3 <= len(v) <= cfg["max_vertices"]
        hull = np.asarray(shapely.Polygon(v).convex_hull.exterior.coords)
        diameter = np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1))
        assert lo - 1e-9 <= diameter <= hi + 1e-9
        assert P.span_orientations(v).size > 0


def test_objects_distinct(objects):
    polys = [shapely.Polygon(v) for v in objects]
    for i in range(len(polys)):
        for j in range(i + 1, len(polys)):
            assert polys[i].symmetric_difference(polys[j]).area > 1e-5, (i, j)


def test_reproducible_from_seed():
    for seed in (0, 7, 123456):
        np.testing.assert_array_equal(R.generate(seed), R.generate(seed))
    assert not np.array_equal(R.generate(1), R.generate(2))
    np.testing.assert_array_equal(R.test_set(3)[2], R.generate(
        _start("test") + 2))


def test_training_and_test_sets_disjoint_and_prefix_stable():
    train, test = R.training_set(30), R.test_set(30)
    assert len(train) == 30 and len(test) == 30
    tp = [shapely.Polygon(v) for v in train]
    for v in test:
        s = shapely.Polygon(v)
        assert all(s.symmetric_difference(t).area > 1e-5 for t in tp)
    np.testing.assert_array_equal(R.training_set(5)[4], train[4])
    for a, b in zip(R.training_set(4, skip=26), train[26:], strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="skip"):
        R.training_set(3, skip=-1)
    train[0][:] = 0.0  # a returned list is the caller's copy
    assert P.area(R.training_set(1)[0]) > 0


@pytest.mark.parametrize("family", R.FAMILIES)
def test_every_family_valid(family):
    for seed in range(20):
        v = R.generate(seed, family)
        assert P.area(P.as_polygon(v)) > 0


def test_families_look_like_their_description():
    convex = [R.generate(s, "convex") for s in range(20)]
    for v in convex:  # convex: equal to its hull
        s = shapely.Polygon(v)
        assert s.convex_hull.area == pytest.approx(s.area, rel=1e-6)
    notched = [shapely.Polygon(R.generate(s, "notched")) for s in range(20)]
    assert sum(p.convex_hull.area > 1.02 * p.area for p in notched) >= 15
    rects = [R.generate(s, "rects") for s in range(20)]
    for v in rects:  # rectilinear: every turn is a right angle
        e = np.roll(v, -1, axis=0) - v
        cos = np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0))
        np.testing.assert_allclose(cos / np.linalg.norm(e, axis=1) ** 2, 0.0, atol=1e-6)


def test_family_mix_in_the_test_set():
    fams = [R.FAMILIES[int(np.random.default_rng(_start("test") + i)
                           .integers(len(R.FAMILIES)))] for i in range(100)]
    assert set(fams) == set(R.FAMILIES)


def test_unknown_family_refused():
    with pytest.raises(ValueError, match="blob, rects, convex, notched"):
        R.generate(0, "spiral")


# sha256 of the vertex bytes of generate(0..3) (mixed) and generate(0..3, family), rounded
# to 1 nm, recorded before the held-out families were added: training and test sets, and
# every dataset built from them, depend on these draws staying the same. Rounded, because
# numpy's cos and exp differ in the last bits between CPUs (AVX-512 or not).
_OLD_FINGERPRINTS = {
    None: "8afb41cf98aac2b1f045f8e3411b6a8954f34609194d44359fc130338634ef52",
    "blob": "345c5957df28ab2c3003f3637490fa7bf34ce6b856da7ef238693cc687b98e01",
    "rects": "ad4b1e41145c643f43b66b4718e60f13ec268a7d4bc902293215acd06de11c4d",
    "convex": "9faa6f033e78770182ece847f93a5555e79b2e796e3d46291e1aca175a45fadc",
    "notched": "9b12742fa1e6d12625a9cad38831a76bc8a488a3a52554b3eb7a108ae301896a",
}


@pytest.mark.parametrize("family", list(_OLD_FINGERPRINTS))
def test_mixed_families_unchanged(family):
    h = hashlib.sha256()
    for seed in range(4):
        h.update(np.ascontiguousarray(np.round(R.generate(seed, family), 9)).tobytes())
    assert h.hexdigest() == _OLD_FINGERPRINTS[family]


def test_family_tuples():
    assert R.FAMILIES == ("blob", "rects", "convex", "notched")
    assert R.ALL_FAMILIES == R.FAMILIES + R.HELD_OUT_FAMILIES
    assert set(R.HELD_OUT_FAMILIES) == {"few_vertex", "bar", "bracket", "key", "star_polygon"}
    with pytest.raises(ValueError, match=", ".join(R.ALL_FAMILIES)):
        R.generate(0, "spiral")


def _neck(v: np.ndarray, r: float) -> bool:
    """True when eroding by ``r`` leaves one piece (no neck thinner than 2 r)."""
    e = shapely.Polygon(v).buffer(-r)
    return isinstance(e, shapely.Polygon) and not e.is_empty


@pytest.mark.parametrize("family", R.HELD_OUT_FAMILIES)
def test_held_out_family_deterministic_and_valid(family):
    cfg = config.load("objects")["random"]
    lo, hi = cfg["size"]
    e = cfg["min_feature"] / 2
    for seed in range(5):
        v = R.generate(seed, family)
        np.testing.assert_array_equal(v, R.generate(seed, family))
        np.testing.assert_array_equal(P.as_polygon(v), v)
        np.testing.assert_allclose(P.centroid(v), 0.0, atol=1e-12)
        assert 3 <= len(v) <= cfg["max_vertices"]
        assert P.span_orientations(v).size > 0
        s = shapely.Polygon(v)
        hull = np.asarray(s.convex_hull.exterior.coords)
        assert lo - 1e-9 <= np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)) <= hi + 1e-9
        # features a pin can feel: opening and closing by the pin diameter change nothing
        # (areas: the opening lies inside, the closing around; GEOS overlays of exactly
        # coincident edges are not reliable)
        opened = s.buffer(-e, join_style="mitre").buffer(e, join_style="mitre")
        closed = s.buffer(e, join_style="mitre").buffer(-e, join_style="mitre")
        assert opened.area > (1 - 1e-3) * s.area and closed.area < (1 + 1e-3) * s.area
        assert _neck(v, 0.99 * e)
    assert not np.array_equal(R.generate(0, family), R.generate(1, family))


def test_held_out_families_look_like_their_description():
    for seed in range(10):
        fv = R.generate(seed, "few_vertex")              # convex, 3 to 6 corners
        s = shapely.Polygon(fv)
        assert 3 <= len(fv) <= 6 and s.convex_hull.area == pytest.approx(s.area, rel=1e-9)
        bar = R.generate(seed, "bar")                    # long, >= 8 mm wide
        rect = np.asarray(shapely.Polygon(bar).minimum_rotated_rectangle.exterior.coords)
        sides = sorted(np.linalg.norm(np.diff(rect[:3], axis=0), axis=1))
        assert 2.8 <= sides[1] / sides[0] <= 7.2 and P.min_width(bar) >= 0.008
        br = R.generate(seed, "bracket")                 # right angles, walls >= 6 mm
        e = np.roll(br, -1, axis=0) - br
        cos = np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0))
        np.testing.assert_allclose(cos / np.linalg.norm(e, axis=1) ** 2, 0.0, atol=1e-6)
        assert _neck(br, 0.003) and not _is_convex(br)
        assert not _is_convex(R.generate(seed, "key"))   # bow, shank and teeth / head
        star = R.generate(seed, "star_polygon")          # a k-fold rotation symmetry
        sp = shapely.Polygon(star)
        assert any(sp.symmetric_difference(shapely.Polygon(P.rotate(star, 2 * np.pi / k)))
                   .area < 1e-3 * sp.area for k in range(3, 9))


def _is_convex(v: np.ndarray) -> bool:
    s = shapely.Polygon(v)
    return s.convex_hull.area < (1 + 1e-9) * s.area


@pytest.mark.parametrize("family", R.HELD_OUT_FAMILIES)
def test_planner_grasps_held_out_families(family):
    from fourpin.planner import plan

    for v in R.family_set(family, 3):
        assert plan(v) is not None


def test_new_sets_deterministic_and_from_their_seeds():
    cfg = config.load("objects")["random"]
    np.testing.assert_array_equal(R.validation_set(3)[2],
                                  R.generate(_start("validation") + 2))
    np.testing.assert_array_equal(R.test2_set(3)[1], R.generate(_start("test2") + 1))
    for k, f in enumerate(R.HELD_OUT_FAMILIES):
        np.testing.assert_array_equal(
            R.family_set(f, 2)[1], R.generate(cfg["family_seed_start"] + 100000 * k + 1, f))
    a = R.validation_set(2)
    a[0][:] = 0.0                                        # the caller's copy
    assert P.area(R.validation_set(1)[0]) > 0
    b = R.family_set("key", 2)
    b[0][:] = 0.0
    assert P.area(R.family_set("key", 1)[0]) > 0


def test_sets_disjoint():
    sets = {name: R.object_set(name, 10) for name in R.SET_NAMES if name != "families"}
    polys = [(name, i, shapely.Polygon(v)) for name, vs in sets.items()
             for i, v in enumerate(vs)]
    for i, (na, ia, pa) in enumerate(polys):
        for nb, ib, pb in polys[i + 1:]:
            assert pa.symmetric_difference(pb).area > 1e-5, (na, ia, nb, ib)


def test_object_set_names():
    assert R.SET_NAMES[:7] == ("test", "test2", "validation", "training", "test3", "test4",
                               "test5")
    assert R.SET_NAMES[7:] == ("families", "families_validation", "families2", "families3",
                               "families4", *(f"family:{f}" for f in R.HELD_OUT_FAMILIES))
    for name in ("test3", "test4", "test5"):
        np.testing.assert_array_equal(R.object_set(name, 2)[1],
                                      R.generate(_start(name) + 1))
    for name, fn in (("test", R.test_set), ("test2", R.test2_set),
                     ("validation", R.validation_set), ("training", R.training_set)):
        for x, y in zip(R.object_set(name, 2), fn(2), strict=True):
            np.testing.assert_array_equal(x, y)
    for x, y in zip(R.object_set("family:bar", 2), R.family_set("bar", 2), strict=True):
        np.testing.assert_array_equal(x, y)
    for bad in ("tests", "family:blob", "family:", "bar"):
        with pytest.raises(ValueError, match="training, test3, test4, test5, families, "
                                             "families_validation, families2, families3, "
                                             "families4, family:"):
            R.object_set(bad, 1)
    with pytest.raises(ValueError, match="few_vertex, bar, bracket, key, star_polygon"):
        R.family_set("blob")


def test_sets_may_not_reach_other_sets_seeds():
    with pytest.raises(ValueError, match="'test' set"):
        R.training_set(1_000_001)
    with pytest.raises(ValueError, match="'validation' set"):
        R.test_set(1_000_001)
    with pytest.raises(ValueError, match="'test2' set"):
        R.object_set("validation", 1_000_001)
    with pytest.raises(ValueError, match="'family:few_vertex' set"):
        R.test2_set(1_000_001)
    with pytest.raises(ValueError, match="'families_validation:few_vertex' set"):
        R.family_set("few_vertex", 50_001)
    with pytest.raises(ValueError, match="'test5' set"):
        R.object_set("test4", 1_000_001)
    with pytest.raises(ValueError, match="'families4:few_vertex' set"):
        R.object_set("families_validation", 5 * 20_001)
    with pytest.raises(ValueError, match="'families2:few_vertex' set"):
        R.object_set("families4", 5 * 10_001)
    with pytest.raises(ValueError, match="'families3:few_vertex' set"):
        R.object_set("families2", 5 * 10_001)
    with pytest.raises(ValueError, match="'family:bar' set"):
        R.object_set("families3", 5 * 10_001)


def test_the_families_set_takes_the_held_out_families_in_turn() -> None:
    k = len(R.HELD_OUT_FAMILIES)
    objs = R.object_set("families", 2 * k + 1)
    for i, poly in enumerate(objs):
        family = R.family_of("families", i)
        assert family == R.HELD_OUT_FAMILIES[i % k]
        np.testing.assert_array_equal(poly, R.family_set(family, i // k + 1)[i // k])
    assert R.family_of("test", 3) is None and R.family_of("family:bar", 3) == "bar"
    for split, offset in (("families_validation", 50_000), ("families2", 80_000),
                          ("families3", 90_000), ("families4", 70_000)):
        cfg = config.load("objects")["random"]
        np.testing.assert_array_equal(          # object 6: the second bar of the split
            R.object_set(split, 7)[6], R.generate(cfg["family_seed_start"] + 100_000
                                                  + offset + 1, "bar"))
        assert R.family_of(split, 6) == "bar"


# Pinned before the named sets moved from code to config/objects.yaml (sets:): the first 10
# objects of every set (SHA-256 of their vertices rounded to 1e-10 m, first 16 hex digits)
# and the full vertices of a few. A change here changes every result on these sets.
_PINNED_DIGESTS: dict[str, str] = {
    "test": "efd90ea99446ea24", "test2": "d89a6f1d7c3580f2",
    "validation": "dd476bdc9c0ca190", "training": "060ee161905dee1e",
    "test3": "d9fc256af49e574a", "test4": "fab90f0173ae8f4b", "test5": "6c30a1a606b75c8c",
    "families": "2dd4c832d35881da", "families_validation": "96a8056efa604339",
    "families2": "88539b8f68ed5996", "families3": "b0cc107dcfc715e7",
    "families4": "6ee4e16c674aa681", "family:few_vertex": "1fa9821c12261578",
    "family:bar": "6ebd6e6c46fbb948", "family:bracket": "5056b349f62ecf17",
    "family:key": "cf5ae1543d3505e9", "family:star_polygon": "ae97c2feeae87d4c",
}
_PINNED_VERTICES: dict[tuple[str, int], list[list[float]]] = {
    ("test", 5): [[-0.03554571574312913, -0.00023885470750434904],
                  [-0.03080842685724402, -0.0165689422805496],
                  [0.01635921943313118, -0.011294565607620148],
                  [0.031879709530232794, -0.003420257693719829],
                  [0.03169792798274673, 0.011155689938129541],
                  [0.010026942587835428, 0.019176775638505353]],
    ("training", 1): [[0.011168322312052925, 0.01580207961045163],
                      [0.009831156726891275, 0.023446927015400416],
                      [-0.02074823289290389, 0.018098264674753825],
                      [-0.013489334002026373, -0.023402335523539607],
                      [0.017090055617768787, -0.018053673182893016],
                      [0.016899031962745694, -0.01696155212504319],
                      [0.021267516194144995, -0.01619745750495082],
                      [0.015536806543452231, 0.016566174230543997]],
    ("family:few_vertex", 1): [[-0.002599087827872379, -0.013540366535779544],
                               [0.01805971855404111, -0.00029916138897694705],
                               [-0.015460630726168732, 0.013839527924756484]],
    ("test5", 5): [[-0.03438301665159198, 0.007199484662847084],
                   [-0.022726546433720872, -0.017111650017088302],
                   [-0.006975317173664439, -0.02726923704843246],
                   [0.025071948873222477, -0.021514561879441604],
                   [0.02947329860975885, 0.004265855316338285],
                   [0.007197922322792552, 0.033069565552569145]],
    ("families", 2): [[-0.0019284820652453322, -0.011498784082829179],
                      [0.010637333467517385, 0.005526164071982037],
                      [0.022222313006152468, -0.0030245060686597655],
                      [0.028897705703577248, 0.006019730995806797],
                      [-0.0027635976297185477, 0.029388383493030933],
                      [-0.00943899032714332, 0.02034414642856436],
                      [0.0021459892114917556, 0.011793476287922551],
                      [-0.010419826321270961, -0.005231471866888662],
                      [-0.022458182212630125, 0.0036538274052749092],
                      [-0.02913357491005491, -0.005390409659191658],
                      [0.0034344811286890486, -0.029428320419459315],
                      [0.010109873826113842, -0.020384083354992755]],
}


def _digest(polys: list[np.ndarray]) -> str:
    h = hashlib.sha256()
    for v in polys:
        h.update(np.round(np.asarray(v), 10).tobytes())
    return h.hexdigest()[:16]


def test_named_sets_draw_the_pinned_objects() -> None:
    assert set(_PINNED_DIGESTS) == set(R.SET_NAMES)
    for name, digest in _PINNED_DIGESTS.items():
        assert _digest(R.object_set(name, 10)) == digest, name
    for (name, i), v in _PINNED_VERTICES.items():
        np.testing.assert_allclose(R.object_set(name, i + 1)[i], v, rtol=0, atol=1e-12)


def test_sets_are_data_in_config(tmp_path, monkeypatch) -> None:
    assert tuple(config.load("objects")["sets"]) == R.SET_NAMES[:12]
    assert R.seed_start("test5") == 7_000_000 and R.seed_start("training") == 0
    with pytest.raises(ValueError, match="no mixed object set 'families'.*test, test2"):
        R.seed_start("families")
    cfg = yaml.safe_load((config.config_dir() / "objects.yaml").read_text())
    cfg["sets"]["test"] = {"seed_start": 1_000_000, "family_offset": 0}
    (tmp_path / "objects.yaml").write_text(yaml.safe_dump(cfg))
    monkeypatch.setenv("FOURPIN_CONFIG_DIR", str(tmp_path))
    config.load.cache_clear()
    try:
        with pytest.raises(ValueError, match="'test'.*one of seed_start or family_offset"):
            R.object_set("test2", 1)
    finally:
        monkeypatch.undo()
        config.load.cache_clear()
