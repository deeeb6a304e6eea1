"""Tests of fourpin.mesh: extrusion, convex decomposition, OBJ for PyBullet."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
import trimesh

from fourpin import config, mesh, shapes
from fourpin import polygon as P
from fourpin import random_objects as R

CASES = [(n, shapes.get(n)) for n in shapes.NAMES] + \
    [(f"random{i}", v) for i, v in enumerate(R.test_set(40))]


@pytest.mark.parametrize("name, poly", CASES, ids=[c[0] for c in CASES])
def test_extrusion_watertight_with_volume_area_times_height(name, poly):
    m = mesh.extrude(poly, 0.04)
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume == pytest.approx(P.area(poly) * 0.04, rel=1e-9)  # positive: normals out
    np.testing.assert_allclose(m.bounds[:, 2], [0.0, 0.04])
    np.testing.assert_allclose(m.center_mass[:2], 0.0, atol=1e-9)   # frame at the centroid
    assert m.center_mass[2] == pytest.approx(0.02)


@pytest.mark.parametrize("name, poly", CASES, ids=[c[0] for c in CASES])
def test_convex_pieces_tile_the_polygon(name, poly):
    pieces = mesh.convex_pieces(poly)
    polys = [shapely.Polygon(p) for p in pieces]
    target = shapely.Polygon(poly)
    union = shapely.union_all(polys)
    assert union.symmetric_difference(target).area < 1e-12 * target.area + 1e-16
    assert sum(p.area for p in polys) == pytest.approx(target.area, rel=1e-9)  # no overlap
    for p in polys:
        assert p.convex_hull.area == pytest.approx(p.area, rel=1e-9)
    for pc in pieces:
        assert P.area(pc) > 0  # CCW
    assert len(pieces) <= len(poly) - 2  # never more than the triangles


def test_piece_counts_near_optimal_for_simple_shapes():
    assert len(mesh.convex_pieces(shapes.get("cube"))) == 1
    assert len(mesh.convex_pieces(shapes.get("H"))) == 3
    assert len(mesh.convex_pieces(shapes.get("cross"))) == 3


def test_triangulation_covers_without_new_vertices():
    v = shapes.get("S")
    tri = mesh.triangulate(v)
    assert tri.shape == (len(v) - 2, 3)
    assert sum(P.area(v[t]) for t in tri) == pytest.approx(P.area(v))


@pytest.mark.physics
def test_obj_groups_and_pybullet_keeps_the_h_notch(tmp_path):
    pybullet = pytest.importorskip("pybullet")
    h = shapes.get("H")
    path = mesh.write_obj(h, 0.04, tmp_path / "h.obj")
    text = path.read_text()
    assert text.count("\no piece_") == len(mesh.convex_pieces(h))
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        col = pybullet.createCollisionShape(pybullet.GEOM_MESH, fileName=str(path),
                                            physicsClientId=cid)
        body = pybullet.createMultiBody(0.0, col, physicsClientId=cid)
        pybullet.changeDynamics(body, -1, collisionMargin=1e-4, physicsClientId=cid)
        # straight down into the notch (x = 0, y = 15 mm): nothing there
        down = pybullet.rayTest([0, 0.015, 0.1], [0, 0.015, -0.1], physicsClientId=cid)[0]
        assert down[0] == -1
        # down onto the crossbar: hits the top face
        bar = pybullet.rayTest([0, 0.0, 0.1], [0, 0.0, -0.1], physicsClientId=cid)[0]
        assert bar[0] == body and bar[3][2] == pytest.approx(0.04, abs=5e-4)
        # sideways into the notch along -y: hits the bar at y = 6 mm, not a hull at 25 mm
        side = pybullet.rayTest([0, 0.1, 0.02], [0, 0.0, 0.02], physicsClientId=cid)[0]
        assert side[0] == body and side[3][1] == pytest.approx(0.006, abs=5e-4)
    finally:
        pybullet.disconnect(cid)


def _read_obj_groups(text: str) -> list[trimesh.Trimesh]:
    """Parse the OBJ written by write_obj into one mesh per ``o`` group."""
    verts, groups = [], []
    for line in text.splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "o":
            groups.append([])
        elif tok[0] == "v":
            verts.append([float(t) for t in tok[1:4]])
        elif tok[0] == "f":
            groups[-1].append([int(t) - 1 for t in tok[1:4]])
    verts = np.array(verts)
    return [trimesh.Trimesh(verts, np.array(f), process=True) for f in groups]


def test_obj_groups_are_closed_convex_prisms(tmp_path):
    v = shapes.get("star")
    path = mesh.write_obj(v, None, tmp_path / "star.obj")
    parts = _read_obj_groups(path.read_text())
    assert len(parts) == len(mesh.convex_pieces(v))
    h = mesh.default_height()
    assert sum(p.volume for p in parts) == pytest.approx(P.area(v) * h, rel=1e-6)
    for p in parts:
        assert p.is_watertight and p.volume > 0
        assert p.convex_hull.volume == pytest.approx(p.volume, rel=1e-6)


def test_mass_and_bad_height():
    v = shapes.get("cube")
    cfg = config.load("objects")
    assert mesh.mass(v) == pytest.approx(cfg["density"] * 0.04 * 0.04 * cfg["height"])
    with pytest.raises(ValueError, match="height must be positive"):
        mesh.extrude(v, 0.0)


def test_objects_yaml_agrees_with_sim_yaml():
    try:
        sim = config.load("sim")
    except FileNotFoundError:
        pytest.skip("no config/sim.yaml")
    obj = config.load("objects")
    s = sim.get("objects", {})
    if "height" in s:
        assert s["height"] == obj["height"]
    if "density" in s:
        assert s["density"] == obj["density"]
    if "color" in s:
        assert list(s["color"]) == list(obj["colours"]["object_rgba"])
    if "color" in sim.get("table", {}):
        assert list(sim["table"]["color"]) == list(obj["colours"]["table_rgba"])
