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
# Seeded random objects (fourpin.random_objects): disjoint seed ranges for the training
# and the held-out test set; the i-th object of a set is generate(seed_start + i).
random:
  training_seed_start: 0
  test_seed_start: 1000000
  validation_seed_start: 2000000   # mixed families: for choosing methods and settings
  test2_seed_start: 3000000        # a second, untouched mixed test set
  test3_seed_start: 5000000        # a third mixed test set, untouched until its one run
  test4_seed_start: 6000000        # a fourth, for the supersampled camera's one run
  test5_seed_start: 7000000        # a fifth, untouched until the stacked-pin judge's one run
  # held-out family k: seeds family_seed_start + 100000 k + i; the splits of that block
  # (fourpin.random_objects): i < 50000 the test set "families", from 50000
  # "families_validation" (for choosing settings), from 70000 "families4" (a fourth test),
  # from 80000 "families2" (a second), from 90000 "families3" (a third)
  family_seed_start: 4000000
  size: [0.035, 0.070]   # m, range of the largest extent (hull diameter)
  max_vertices: 64       # GQS cost grows with the edge count
  min_feature: 0.006     # m (the pin diameter): thinner parts and narrower notches are removed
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
