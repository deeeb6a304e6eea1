# The PyBullet cell (fourpin.sim): physics, friction, arm and gripper control, workspace,
# objects and the Table 1 disturbance test. SI units: m, s, kg, N, rad.
# World frame {W}: z up, origin at the UR5e base (DH frame 0) which stands on the table
# top (z = 0).
# ROS frame ids (REP 103/105) beside the URDF's links (base_link ... tool0, gripper_frame
# = {G}, camera_link): the one list the nodes use
frames:
  world: world                  # {W}; world -> base_link from arm.base_xyz / base_yaw
  gripper: gripper_frame        # {G}, the URDF link
  camera_mount: camera_link     # the URDF link of the in-hand camera (axes of {G})
  # the image frame, REP 103 optical (z forward, x right = u, y down = v): {G}'s axes
  # already are (config/camera.yaml), so camera_link -> camera_optical_frame is identity
  camera: camera_optical_frame
  object: object                # the object frame {O} (config/objects.yaml), /tf of world
physics:
  # s; 500 Hz. At 250 Hz the solver lets a 27 g object squeezed by 2 x 20 N between 3 mm
  # pins creep out of its planned valley (measured: star, cube, X escape with no push)
  time_step: 0.002
  # PGS iterations and friction model, measured on the Table 1 rig (near-zero friction,
  # 1-5 N): 50 iterations + friction cone hold all 8 shapes at 9.4x real time; with the
  # pyramid (two orthogonal friction directions per contact, Bullet's classic model; the
  # cone costs 1.5x per iteration for a friction bound that differs at most by sqrt(2)
  # along the diagonals, and not at all with near-zero friction) 40 iterations hold the
  # star 20/20 at ~22x, while 30 let its tip, wedged between two pins 10 mm apart,
  # blow out of the grasp (15/20)
  solver_iterations: 40
  cone_friction: false
  gravity: -9.81            # m/s^2 along z_W
  # contact error reduction: 0.2 (Bullet default) lets a frictionless star tip wedge
  # 9 mm between two pins under the 20 N squeeze (measured); 0.5 holds the geometry
  contact_erp: 0.5
  # m, margin of the objects' convex hulls: Bullet's default (~1-2 mm, added outside the
  # hull) would make every object 2-4 mm wider than its cross-section for 3 mm pins
  collision_margin: 0.0001

# Friction (Coulomb, PyBullet lateralFriction). Rationale:
#   pins: hardened steel on 3D-printed PLA, dry: mu ~ 0.2-0.4 (PLA-steel pin-on-disc
#         tests), we take 0.3;
#   table: PLA on a laminated wooden table top, dry: mu ~ 0.4-0.6, we take 0.5;
#   near_zero: the "form, not friction" runs use 0.001 on pins AND table, so the object's
#         weight is carried by the (frictionless) table and only the pins' geometry can
#         resist a planar force.
# Objects use Bullet friction anchors (static friction holds position; without them the
# velocity-level friction lets squeezed Z and star columns ratchet into tilting, measured).
friction:
  pin: 0.3
  table: 0.5
  object: 1.0               # PyBullet multiplies the two bodies' coefficients; 1.0 = neutral
  near_zero: 0.001
  spinning: 0.0             # no torsional friction: a planar escape must be stopped by form
  rolling: 0.0

table:
  size: [1.2, 1.0, 0.05]    # m, box; its top face is the plane z_W = 0
  centre_xy: [0.45, 0.0]    # m
  # colour: config/objects.yaml colours.table_rgba (shared with the vision code)

objects:
  # height, density and colours: config/objects.yaml (one definition for mesh, vision, sim)
  spawn_area:               # planar pose of the object frame in {W}
    x: [0.40, 0.55]
    y: [-0.12, 0.12]
    gamma: [-3.14159, 3.14159]

arm:
  base_xyz: [0.0, 0.0, 0.0]
  # the DH base frame's x axis points away from the work area (as UR's "base" vs
  # ur_description's base_link): turn it by pi so the arm faces the table at +x_W
  base_yaw: 3.14159265
  # home: {G} at (0.475, 0, 0.25) m, approach axis down, x_G = x_W (elbow up, rad)
  home: [-0.2845, -1.5774, 1.9917, -1.9851, -1.5708, -1.8552]
  position_gain: 0.3        # PyBullet POSITION_CONTROL positionGain (Kp, normalised)
  velocity_gain: 1.0
  max_joint_speed: 1.0      # rad/s used for planned motions (driver limit 3.1416 rad/s)
  # rad/s^2, the joints' deceleration when a FollowJointTrajectory goal is cancelled or
  # stopped (sim_node): all joints brake together, from the full 3.14 rad/s in 0.8 s, from
  # the planned 1 rad/s in 0.25 s. UR-like: a few rad/s^2 (URScript's default movej
  # acceleration is 1.4 rad/s^2), well within the 150 / 28 N m of the UR5e's joints
  max_acceleration: 4.0
  settle_tolerance: 0.001   # rad, a joint target counts as reached (grasp_node waits on it)

gripper:
  # p1, p2 (palm gears) and r (belt) set the pins' x slides, stiff position axes; q (the
  # centre motors) is a force-limited DC-motor axis: max_effort, max_speed from gripper.yaml.
  spread_max_force: 100.0   # N per pin slide while it moves (fixed to its palm on arrival)
  belt_max_force: 1000.0    # N, the belt coupling both palms' centre axes (q1 = q2)
  spread_speed: 0.05        # m/s, pin / palm repositioning speed
  position_gain: 0.2
  housing_height: 0.080     # m, flange (tool0) -> {G} origin along z_G (camera at {G})
  contact_distance: 0.0005  # m, a pin "touches" the object closer than this

grasp:
  pin_tip_clearance: 0.006  # m, pin tips above the table top while grasping
  lift_height: 0.10         # m
  approach_height: 0.15     # m, {G} above its grasp pose before the straight descent
  pregrasp_tolerance: 0.002 # m, {G} farther than this from the pre-grasp pose: the arm
                            # stalled on its way, and the trial fails before the descent
  search_height: 0.45       # m, {G} above the table in the locating view (sees the spawn area)
  close_time: 1.5           # s, max time the palms get to close
  hold_threshold: 0.005     # m, object must follow the gripper within this during the lift

disturbance:                # Table 1 prototype experiment (paper Sec. 4.2)
  duration: 5.0             # s, simulated time the planar force acts
  settle_time: 0.5          # s, closing + settling before the force, and after it
  ranges:                   # N, force magnitude uniform in [lo, hi]; direction uniform
    none: [0.0, 0.0]
    1n: [0.0, 1.0]
    5n: [1.0, 5.0]
  placement_noise: [0.0005, 0.0087]   # (m, rad) std of the manual placement (0.5 mm, 0.5 deg)
  threshold_position: 0.002           # m, success: pose relative to {G} moved less than this
  threshold_angle: 0.0349             # rad (2 deg)

# Certified form closure (fourpin.sim.push.certify): where the physics left a grasp, the
# pins, the object and its supports go to friction.near_zero and the object's weight is
# cancelled at its centre of mass; it must then stay within the disturbance thresholds
# under a push at the centre of mass and one off it, and the contacts reached must be a
# first-order form closure (Trinkle's LP). Friction alone holds ~12 N here (pin mu 0.3,
# 2 x 20 N squeeze), so a 5 N push with friction cannot tell form from friction.
certification:
  force: 5.0                # N, each push (constant, random planar direction)
  duration: 5.0             # s per push
  max_offset: 0.015         # m, the second push acts up to this far from the CoM (a torque)
  # the frictionless support along z that carries the weight: a critically damped spring
  # of this natural frequency (stable at the 2 ms step for any object mass)
  support_frequency: 100.0  # rad/s
  # s of quasi-static settling (velocities zeroed) after the contacts are rebuilt with the
  # changed friction: a rebuilt contact set kicks a wedged tip out otherwise (measured:
  # the star's planner grasp, frictionless from the start, 6.5 mm without it, 0.15 mm with)
  recontact_time: 0.1
  # PGS iterations of the certification rig alone (the cell and Table 1 keep
  # physics.solver_iterations). A frictionless column squeezed 2 x 20 N into a pin wedge is
  # a stiffer contact problem than a close with friction: at 40 iterations the solver
  # squirts such grasps out of valleys 0.9-3.1 mm deep (families_validation bars, both
  # push draws failing) and passes some 0.3-0.5 mm ones; 200 agrees with 400 and with 200
  # at a 1 ms step on 18-19 of 20 such draws, 100 on 16 (docs/results.md, "A converged
  # judge"). Costs ~1.5 s per certification.
  solver_iterations: 200
  # stacked cylinders per pin, on the certification rig alone. Bullet keeps at most four
  # points in a pin's contact manifold with the column. When a push starts, the pins'
  # contact points can fall away (measured: 13 to 7 in two steps); the frictionless
  # column tilts over what is left and is flung out of a valley 1.9 mm deep
  # (families_validation bar 31, 2 of 6 push draws with 1 cylinder, 0 of 6 with 4).
  # Each piece keeps its own manifold.
  pin_segments: 4
