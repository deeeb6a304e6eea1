# The four-pin gripper: ONE definition of its frame, parameter ranges and pins.
# Every part of fourpin (core, sim, learning, ROS nodes) reads this file through
# fourpin.config. SI units: metres, newtons.
#
# Gripper frame {G}: origin midway between the palms; x along the palms (pin-pair
# direction); y the closing direction; z the approach axis (gripper -> object).
#   palm 1: f1 = (r/2 - p1/2, +q/2), f2 = (r/2 + p1/2, +q/2)
#   palm 2: f3 = (-r/2 - p2/2, -q/2), f4 = (-r/2 + p2/2, -q/2)
#
# Values: a motor-driven four-pin gripper in the size class of CASIA V2-like designs:
# 6 mm steel pins, palm gear spreads each pair 10..80 mm, the belt-driven centre axes
# open the palms to 100 mm and shift them +-40 mm along x.
pin_radius: 0.003        # m, pins are cylinders; q is measured between pin axes
pin_length: 0.060        # m, below the palm
ranges:                  # [min, max], m
  p1: [0.010, 0.080]
  p2: [0.010, 0.080]
  q:  [0.008, 0.100]
  r:  [-0.040, 0.040]
max_effort: 20.0         # N, closing force limit of the centre motors (per palm)
max_speed: 0.05          # m/s, palm closing speed
