# The in-hand top-view camera, mounted at the bottom of the gripper at the origin of
# {G}, looking along +z_G (the approach axis). Optical frame = {G}'s axes: image
# columns (u) grow with x_G, rows (v) with y_G. SI units.
width: 256               # px (paper: 256x256x3)
height: 256
fov_deg: 45.0            # vertical = horizontal field of view (square pixels)
view_distance: 0.15      # m, camera centre -> object top face during the pre-grasp view
near: 0.01               # m, clipping planes
far: 1.0
# samples per pixel along each axis of the rendered in-hand camera (fourpin.sim.camera):
# TinyRenderer samples pixel centres only, and its staircase edges read as 0.2-0.5 mm
# bumps on the recovered contour, fake valleys on thin bars. 2 x 2 blends edge pixels by
# coverage (an image costs 4 x: about 60 ms at 256 px on this CPU, 260 ms at 4 x 4)
supersample: 2
train_size: 64           # px, smaller square images used for CPU training (resize)
# The third-person camera of `fourpin animate` (fourpin.sim.camera.ThirdPersonCamera):
# fixed beside the cell, looking at a point target_height above the object's spawn place,
# from eye_offset (in {W}) away from it; PyBullet's TinyRenderer, shaded by one light
# (TinyRenderer keeps the last image's light: the in-hand camera's is flat).
third_person:
  eye_offset: [0.26, -0.32, 0.08]   # m, eye - target in {W}
  target_height: 0.10               # m, above the table top
  fov_deg: 45.0                     # vertical field of view
  near: 0.02                        # m, clipping planes
  far: 3.0
  light_direction: [0.5, -1.0, 1.5] # towards the light, in {W}
  light: [0.55, 0.5, 0.1]           # ambient, diffuse, specular coefficients
