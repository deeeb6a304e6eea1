# Objects: the extruded cross-sections (the paper's eight shapes and seeded random ones).
# Read through fourpin.config by fourpin.mesh, fourpin.random_objects and fourpin.vision.
# SI units: metres, kilograms. config/sim.yaml repeats height, density and colours for the
# PyBullet cell; tests/test_mesh.py fails if the two files disagree.
#
# Object frame: the cross-section lies in its x-y plane with the origin at the area
# centroid; the prism is extruded along +z from its base at z = 0 to z = height.
height: 0.040            # m, extrusion height (the column the 0.060 m pins hold)
# 3D-printed PLA parts as in the paper: PLA is 1240 kg/m^3, printed at ~30 % infill
# -> 400 kg/m^3; mass = density * area * height (the H: 1.664e-3 m^2 -> 0.027 kg).
density: 400.0           # kg/m^3
# Friction is a property of a pair of surfaces: the pin-object and table-object
# coefficients live in config/sim.yaml (friction:), not here.
# Colours (RGBA, 0..1) shared by the simulator's renderer, the reference rasteriser
# (fourpin.vision.camera.CameraModel.render_polygon) and the segmentation
# (fourpin.vision.contour): a near-black object on a light-grey table.
colours:
  object_rgba: [0.10, 0.10, 0.12, 1.0]
  table_rgba: [0.90, 0.90, 0.90, 1.0]
# Seeded random objects (fourpin.random_objects): generate(seed) draws one object of a
# mixed family, generate(seed, family) one of the given family; the named sets below say
# which seeds.
random:
  size: [0.035, 0.070]   # m, range of the largest extent (hull diameter)
  max_vertices: 64       # GQS cost grows with the edge count
  min_feature: 0.006     # m (the pin diameter): thinner parts and narrower notches are removed
  # held-out family k (fourpin.random_objects.HELD_OUT_FAMILIES) owns the seeds
  # family_seed_start + family_seed_stride * k + j, j < family_seed_stride
  family_seed_start: 4000000
  family_seed_stride: 100000
# The named object sets (fourpin.random_objects.object_set, SET_NAMES in this order). A
# result names its set, so a set's seeds never change; the ranges are disjoint (a set that
# would reach another's first seed is refused).
# - seed_start: a mixed set, object i is generate(seed_start + i);
# - family_offset: the held-out families in turn, object i of family k = i mod 5 is
#   generate(family_seed_start + family_seed_stride * k + family_offset + i // 5, family);
#   "family:<name>" is the "families" split of one family alone.
sets:
  test: {seed_start: 1000000}          # the held-out mixed test set
  test2: {seed_start: 3000000}         # a second, untouched mixed test set
  validation: {seed_start: 2000000}    # mixed: for choosing methods and settings
  training: {seed_start: 0}            # mixed: for learning
  test3: {seed_start: 5000000}         # a third mixed test set, untouched until its one run
  test4: {seed_start: 6000000}         # a fourth, for the supersampled camera's one run
  test5: {seed_start: 7000000}         # a fifth, untouched until the stacked-pin judge's one run
  families: {family_offset: 0}         # the held-out family test set
  families_validation: {family_offset: 50000}   # for choosing settings
  families2: {family_offset: 80000}    # a second family test set
  families3: {family_offset: 90000}    # a third
  families4: {family_offset: 70000}    # a fourth
# Bounds on every cross-section that fourpin.polygon.as_polygon accepts (files, ROS
# requests, the camera's contour). The vertex count is refused first, in O(1): the
# validity checks and the planner grow with N (a 512-vertex polygon validates in ~10 ms
# and plans in ~0.15 s; 5000 vertices stalled a node for 20-40 s). The camera's contour
# keeps at most 64 vertices and random objects 64 (random.max_vertices).
limits:
  max_vertices: 512
  # the narrowest width must span this many camera pixels at view_distance
  # (config/camera.yaml: 3 px = 1.5 mm at 256 px); thinner, the camera sees a line
  min_width_px: 3
# Parts from meshes (fourpin.parts) and the mesh sets (fourpin.part_sets).
meshes:
  min_contact: 0.002          # m, a part must rise this far above the pins' tips
  outline_tolerance: 0.0001   # m, simplification of the outline (1/5 camera pixel)
  outline_max_vertices: 64    # the tolerance doubles until the outline has at most this
  # pybullet_data's random_urdfs/NNN/NNN.obj: 1,000 procedural meshes (unions of convex
  # pieces). 000-099 are reserved for an outside check: never loaded (fourpin.part_sets
  # refuses them before it forms a path). Each part is scaled so that its largest
  # horizontal extent, resting on its most likely pose, is size_i = size[0] + (size[1] -
  # size[0]) * frac(i * 0.6180339887) (a fixed, well-spread size per index, m).
  random_urdfs:
    reserved: [0, 99]
    size: [0.035, 0.070]      # m, as random.size
    splits:                   # inclusive index ranges, fixed before any use
      train: [100, 699]
      validation: [700, 799]
      test: [800, 999]
  # pybullet_data's named meshes for a demo: file under pybullet_data, scale (one factor
  # or one per axis) to metres, stable pose (0: the most likely)
  named_meshes:
    - {name: duck, file: duck.obj, scale: 0.03, pose: 0}
    - {name: bunny, file: bunny.obj, scale: 0.03, pose: 0}
    - {name: teddy, file: teddy2_VHACD_CHs.obj, scale: 0.06, pose: 0}
    - {name: jenga, file: jenga/jenga.obj, scale: [0.075, 0.025, 0.015], pose: 0}
    - {name: torus, file: torus/torus_textured.obj, scale: 0.04, pose: 0}
    - {name: domino, file: domino/domino.obj, scale: 1.0, pose: 2}   # on its long edge
    - {name: stone, file: stone.obj, scale: 0.12, pose: 0}
  # (lego/lego.obj is not watertight: refused; mug.obj neither)
