# Command for the four-pin parallel gripper (topic /fourpin_gripper/command).
# Parameters in the gripper frame {G} (origin midway between the palms, x along the
# palms, y the closing direction, z the approach axis); ranges in config/gripper.yaml.
# Palm 1 holds f1, f2 at x = r/2 -+ p1/2 on y = +q/2; palm 2 holds f3, f4 at
# x = -r/2 -+ p2/2 on y = -q/2.

float64 p1          # m, distance between pins f1 and f2 (palm 1), along x of {G}
float64 p2          # m, distance between pins f3 and f4 (palm 2), along x of {G}
float64 q           # m, distance between the two palm lines (pin axes), along y of {G}
float64 r           # m, signed x offset in {G} between the mid-points of f1f2 and f3f4
float64 max_effort  # N, closing force limit per palm; <= 0 means the configured default
