"""Parts from meshes (fourpin.parts), the mesh sets (fourpin.part_sets), zero-width slivers
(fourpin.polygon), ``fourpin plan --mesh`` and a part in physics (fourpin.sim.objects)."""

from __future__ import annotations

import builtins
import json

import numpy as np
import pytest
import shapely
import trimesh

from fourpin import mesh, part_sets, parts, shapes
from fourpin import polygon as P
from fourpin.cli import main
from fourpin.planner import plan

MM = 1e-3
# a ring that runs (7.38, 6.07) -> (7.38, -3.33) -> (7.38, 6.89) mm, its x micrometres apart
# (as sliced from a mesh): a zero-width slit 13 mm deep that as_polygon used to pass
SLIT = np.array([[-20, -10], [20, -10], [20, 10], [7.382, 10], [7.3812, 6.07],
                 [7.3796, -3.33], [7.3805, 6.89], [7.0, 10], [-20, 10]]) * MM


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 40 x 30 x 20 mm box and a 30 mm cylinder 30 mm tall, as STL and OBJ (metres)
    and the box in millimetres as PLY."""
    d = tmp_path_factory.mktemp("meshes")
    box = trimesh.creation.box((0.040, 0.030, 0.020))
    cyl = trimesh.creation.cylinder(0.015, 0.030, sections=48)
    out = {}
    for name, m in (("box", box), ("cylinder", cyl)):
        for ext in ("stl", "obj"):
            out[f"{name}.{ext}"] = d / f"{name}.{ext}"
            m.export(out[f"{name}.{ext}"])
    out["box_mm.ply"] = d / "box_mm.ply"
    trimesh.creation.box((40.0, 30.0, 20.0)).export(out["box_mm.ply"])
    open_box = box.copy()
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)   # one triangle missing
    out["open.stl"] = d / "open.stl"
    open_box.export(out["open.stl"])
    return out


@pytest.mark.parametrize("ext", ["stl", "obj"])
def test_box_rests_on_its_largest_face_and_plans(files, ext):
    part = parts.load(files[f"box.{ext}"])
    assert part.height == pytest.approx(0.020, abs=1e-6)
    assert part.band == pytest.approx((0.006, 0.020), abs=1e-6)
    assert P.area(part.polygon) == pytest.approx(0.040 * 0.030, rel=1e-4)
    np.testing.assert_allclose(P.centroid(part.polygon), 0.0, atol=1e-9)
    assert part.volume == pytest.approx(0.040 * 0.030 * 0.020, rel=1e-4)
    assert part.mass() == pytest.approx(400.0 * part.volume)
    # object frame: z down from the top face, the part on z in [0, height]
    np.testing.assert_allclose(part.mesh.bounds[:, 2], [0.0, part.height], atol=1e-6)
    np.testing.assert_allclose(part.center_mass, [0.0, 0.0, 0.010], atol=1e-6)
    assert part.pose == 0 and part.poses == 6 and part.notes == ()
    g = plan(part.polygon)
    assert g is not None and g.form_closure


@pytest.mark.parametrize("ext", ["stl", "obj"])
def test_cylinder_stands_and_has_no_form_closure(files, ext):
    part = parts.load(files[f"cylinder.{ext}"])
    assert part.height == pytest.approx(0.030, abs=1e-6)
    assert P.area(part.polygon) == pytest.approx(
        0.5 * 48 * 0.015 ** 2 * np.sin(2 * np.pi / 48), rel=1e-4)
    assert plan(part.polygon) is None            # a disc turns between any four pins


def test_outline_is_in_the_object_frame_of_the_mesh(tmp_path):
    """An L-shaped prism: the outline is the top view of the part in its object frame (z
    down), so the prism of an L drawn z-up is seen mirrored (y -> -y), and never twisted."""
    ell = np.array([[0, 0], [0.04, 0], [0.04, 0.012], [0.012, 0.012], [0.012, 0.035],
                    [0, 0.035]])
    mesh.extrude(ell, 0.012).export(tmp_path / "ell.stl")
    part = parts.load(tmp_path / "ell.stl")
    top = shapely.union_all(shapely.polygons(part.mesh.triangles[:, :, :2]))
    assert top.symmetric_difference(shapely.Polygon(part.polygon)).area < 1e-9
    upright = part.transform[2, 2] < 0                # the file's z up is the frame's z down
    seen = ell * [1, -1] if upright else ell
    seen = P.centered(P.as_polygon(seen))
    # the same polygon up to a turn about z: compare the sorted interior angles and area
    assert P.area(part.polygon) == pytest.approx(P.area(seen), rel=1e-6)
    ours = shapely.Polygon(part.polygon)
    best = min(shapely.Polygon(P.rotate(seen, a)).symmetric_difference(ours).area
               for a in np.linspace(0, 2 * np.pi, 3600, endpoint=False))
    assert best < 0.01 * ours.area


def test_other_poses_and_millimetre_scale(files):
    mm = parts.load(files["box_mm.ply"], scale=0.001)
    assert mm.height == pytest.approx(0.020, abs=1e-6)
    side = parts.load(files["box.stl"], pose=2)          # a less likely face
    assert side.probability <= mm.probability
    assert side.height in (pytest.approx(0.030, abs=1e-6), pytest.approx(0.040, abs=1e-6))
    with pytest.raises(ValueError, match="pose 6 is out of range: the part has 6 stable"):
        parts.load(files["box.stl"], pose=6)
    with pytest.raises(ValueError, match="millimetres"):
        parts.load(files["box_mm.ply"])


@pytest.mark.parametrize("mesh, message", [
    (trimesh.creation.box((0.2, 0.15, 0.02)), "larger than the gripper can span"),
    (trimesh.creation.box((0.04, 0.03, 0.007)), "part is too low"),
    (trimesh.creation.box((0.04, 0.03, 0.08)), "part is too tall"),    # standing up
    (trimesh.creation.box((0.004, 0.003, 0.003)), "too low|too small"),
    (trimesh.creation.box((0.04, 0.001, 0.03)), "too small: its minimum width"),  # on edge
])
def test_bad_sizes_refused(mesh, message):
    m = parts.prepare(mesh.vertices, mesh.faces)
    t, _ = parts.stable_poses(m)
    heights = [float(np.ptp((m.vertices @ r[:3, :3].T)[:, 2])) for r in t]
    pose = int(np.argmax(heights)) if "tall" in message or "width" in message else 0
    with pytest.raises(ValueError, match=message):
        parts.from_mesh(m, pose)


def test_bad_meshes_refused_with_a_reason(files, tmp_path):
    with pytest.raises(ValueError, match="not watertight: of its 18 edges 3 bound one face"):
        parts.load(files["open.stl"])
    with pytest.raises(FileNotFoundError):
        parts.load(tmp_path / "nothing.stl")
    flat = trimesh.Trimesh([[0, 0, 0], [0.03, 0, 0], [0, 0.03, 0]], [[0, 1, 2], [0, 2, 1]],
                           process=False)
    with pytest.raises(ValueError, match="zero volume|not watertight"):
        parts.prepare(flat.vertices, flat.faces)
    with pytest.raises(ValueError, match="not finite"):
        parts.prepare([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="scale must be a positive"):
        parts.load(files["box.stl"], scale=-1.0)


def test_zero_width_slit_refused_and_removed():
    with pytest.raises(ValueError, match=r"zero-width slit at vertex 5 \(7.38, -3.33\) mm"):
        P.as_polygon(SLIT)
    clean, notes = P.remove_slivers(SLIT)
    assert len(notes) == 1 and "zero-width slit at (7.38, -3.33) mm" in notes[0]
    v = P.as_polygon(clean)
    assert P.area(v) == pytest.approx(P.area(SLIT), rel=1e-4)
    fin = np.array([[-20, -10], [20, -10], [20, 10], [7.39, 10], [7.3812, 16.07],
                    [7.3805, 10], [-20, 10]]) * MM
    with pytest.raises(ValueError, match="zero-width spike"):
        P.as_polygon(fin)
    assert len(P.as_polygon(P.remove_slivers(fin)[0])) == 4


@pytest.mark.parametrize("name", shapes.NAMES)
@pytest.mark.parametrize("kind, out", [("spike", 1.0), ("slit", -1.0)])
def test_slivers_on_every_shape_refused_and_cut(name, kind, out):
    """A 3 mm fin 2 um wide out of (or a slit into) the middle of a shape's longest edge."""
    v = shapes.get(name)
    assert P.slivers(v) == []
    k = int(np.argmax(np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)))
    a, b = v[k], v[(k + 1) % len(v)]
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([t[1], -t[0]]) * out                 # outward normal of a CCW edge
    mid = (a + b) / 2
    fin = [mid - 1e-6 * t, mid + 3e-3 * n, mid + 1e-6 * t]
    bad = np.vstack([v[:k + 1], fin, v[k + 1:]])
    with pytest.raises(ValueError, match=f"zero-width {kind}"):
        P.as_polygon(bad)
    clean, notes = P.remove_slivers(bad)
    assert len(notes) == 1 and kind in notes[0]
    assert P.area(P.as_polygon(clean)) == pytest.approx(P.area(v), rel=1e-6)


def test_sharp_real_corners_are_no_slivers():
    # a 2 deg needle, 25 mm long: thin, but no zero-width feature
    t = np.deg2rad(1.0)
    needle = np.array([[0, 0], [0.025, -0.025 * np.tan(t)], [0.025, 0.010], [-0.010, 0.010],
                       [-0.010, -0.010], [0.0, -0.010]])
    assert P.slivers(needle) == []


def test_cli_plans_a_mesh(files, capsys):
    assert main(["plan", "--mesh", str(files["box_mm.ply"]), "--scale", "0.001",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["form_closure"] and out["part"]["height"] == pytest.approx(0.020, abs=1e-6)
    assert main(["plan", "--mesh", str(files["cylinder.stl"]), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["form_closure"] is False
    assert main(["plan", "--mesh", str(files["open.stl"])]) == 2
    assert "not watertight" in capsys.readouterr().err
    assert main(["plan", "--shape", "H", "--pose", "1"]) == 2
    assert "go with --mesh" in capsys.readouterr().err


# -- the mesh sets ------------------------------------------------------------------------
def test_reserved_indices_refused_without_touching_a_file(monkeypatch):
    def no(*args, **kwargs):
        raise AssertionError("a file was touched")
    monkeypatch.setattr(builtins, "open", no)
    monkeypatch.setattr(trimesh, "load", no)
    monkeypatch.setattr(part_sets, "data_path", no)
    for call in (part_sets.mesh_file, part_sets.part, part_sets.urdf_scale,
                 part_sets.target_size):
        with pytest.raises(ValueError, match="index 42 is reserved for the outside check"):
            call(42)
    with pytest.raises(ValueError, match="reserved"):
        part_sets.check_index(0)
    # by path too: the guard comes before the file is looked at
    with pytest.raises(ValueError, match="random_urdfs/042 is reserved"):
        parts.load("/nowhere/pybullet_data/random_urdfs/042/042.obj")
    with pytest.raises(ValueError, match="out of range"):
        part_sets.check_index(1000)


def test_splits_are_disjoint_and_ours():
    names = part_sets.split_names()
    assert names == ("train", "validation", "test")
    sets = [set(part_sets.split(n)) for n in names]
    assert sum(map(len, sets)) == len(set.union(*sets)) == 900
    assert min(set.union(*sets)) == 100
    with pytest.raises(ValueError, match="unknown mesh split"):
        part_sets.split("reserved")


@pytest.mark.parametrize("index", [700, 703, 705])
def test_validation_meshes_load(index):
    part = part_sets.part(index)
    assert 0.008 <= part.height <= 0.066
    assert P.diameter(part.polygon) >= part_sets.target_size(index) * 0.5
    assert part.source == f"random_urdfs/{index}"


@pytest.mark.slow
def test_usable_reports_every_refusal():
    ok, refused = part_sets.usable("validation")
    assert sorted(ok + list(refused)) == part_sets.split("validation")
    assert len(ok) >= 60 and all(r.startswith(f"random_urdfs {i}") for i, r in refused.items())


@pytest.mark.parametrize("name", [e["name"] for e in part_sets.named()])
def test_named_meshes_load(name):
    part = part_sets.named_part(name)
    assert len(part.polygon) >= 3


# -- physics ------------------------------------------------------------------------------
def test_part_spawned_as_its_mesh_rests_at_its_height(files, tmp_path, monkeypatch):
    from fourpin.sim.objects import ObjectFactory, frame_pose, part_files, planar_pose
    from fourpin.sim.pybullet_world import World
    monkeypatch.setenv("FOURPIN_CACHE_DIR", str(tmp_path))
    part = parts.load(files["box.obj"])
    w = World()
    try:
        w.add_table()
        f = ObjectFactory(w)
        obj = f.spawn_part(part, (0.45, 0.02, 0.4))
        assert obj.mass == pytest.approx(400.0 * 0.040 * 0.030 * 0.020, rel=1e-4)
        w.step(w.steps_for(1.0))
        t = frame_pose(w, obj)
        assert t[2, 3] == pytest.approx(part.height, abs=5e-4)   # top face at its height
        assert t[2, 2] == pytest.approx(-1.0, abs=1e-4)
        assert tuple(planar_pose(t)) == pytest.approx((0.45, 0.02, 0.4), abs=1e-3)
        visual, collision = part_files(part)
        assert visual.parent.parent == tmp_path / "parts" and collision.is_file()
        f.close()
    finally:
        w.close()


def test_concave_part_decomposed_and_resting(tmp_path, monkeypatch):
    from fourpin.sim.objects import ObjectFactory, frame_pose, part_files
    from fourpin.sim.pybullet_world import World
    monkeypatch.setenv("FOURPIN_CACHE_DIR", str(tmp_path))
    part = part_sets.named_part("bunny")
    w = World()
    try:
        w.add_table()
        obj = ObjectFactory(w).spawn_part(part, (0.45, 0.0, 0.0))
        w.step(w.steps_for(1.0))
        assert frame_pose(w, obj)[2, 3] == pytest.approx(part.height, abs=1e-3)
        text = part_files(part)[1].read_text()
        assert text.count("\no ") + text.startswith("o ") > 1      # several convex pieces
    finally:
        w.close()
