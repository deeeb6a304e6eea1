# The in-hand top-view camera, mounted at the bottom of the gripper at the origin of
# {G}, looking along +z_G (the approach axis). Optical frame = {G}'s axes: image
# columns (u) grow with x_G, rows (v) with y_G. SI units.
width: 256               # px (paper: 256x256x3)
height: 256
fov_deg: 45.0            # vertical = horizontal field of view (square pixels)
view_distance: 0.15      # m, camera centre -> object top face during the pre-grasp view
near: 0.01               # m, clipping planes
far: 1.0
train_size: 64           # px, smaller square images used for CPU training (resize)
