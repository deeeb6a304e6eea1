# Learning pipeline (dataset -> VAE -> PPO), CPU default. SI units: m, rad, s.
# Read by fourpin.learn.*; `fourpin dataset|train-vae|train-policy|evaluate-policy
# [--config FILE]` take another file of the same layout (e.g. config/vae_paper.yaml).
seed: 0

dataset:
  path: data/dataset_64.npy     # uint8 (N, H, W, 3) memmap; metadata in <path>.meta.npz
  n_images: 30000
  n_objects: 1000               # objects drawn from fourpin.random_objects.training_set
  renderer: model               # model: CameraModel.render_polygon | pybullet: sim camera
  # Observation (fourpin.learn.observation): rendered at camera.yaml size; canonical:
  # centred on the object's image centroid and turned to its principal axis, then the
  # central crop (m) is area-resized to image_size (px, square).
  canonical: true
  crop: 0.096                   # m (objects reach at most ~0.047 m from their centroid)
  image_size: 64
  seed: 1

# The PPO env's pool (same camera and observation as the dataset), `fourpin dataset
# --pool` (~8 min, 2 GB): one view each of as many objects as PPO has episodes, so nearly
# every episode is a new shape and the policy cannot memorise shapes (pools of 5000 /
# 40,000 / 160,000 objects: docs/learning.md, "How many training objects").
pool:
  path: data/pool160k_64.npy
  n_images: 160000
  n_objects: 160000             # random_objects.training_set(160000): disjoint from test_set
  seed: 5

# Object pose in the view frame {V} (the gripper frame at the pre-grasp view, camera.yaml
# view_distance above the object) when the image is taken: the node centres the camera
# roughly over the object, so the area centroid lies within +-xy_jitter of the axis.
view:
  xy_jitter: 0.020              # m, uniform per axis
  gamma: [-3.141592653589793, 3.141592653589793]   # rad, uniform

vae:
  path: models/vae.pt
  run_dir: runs/vae               # per-epoch checkpoint (weights + optimizer)
  image_size: 64
  latent_dim: 128
  base_channels: 16
  max_channels: 64
  beta: 1.0                     # KL weight
  epochs: 10
  batch_size: 128
  lr: 1.0e-3
  val_fraction: 0.05
  threads: 1                    # the cores are shared; one thread wastes none spinning
  seed: 2

# The policy's action, normalised to [-1, 1]^6, read relative to the silhouette seen in
# the image (fourpin.learn.action.ActionMap): theta = grasp_rotation * a5 (rad, a half turn
# suffices: turning by pi swaps p1 and p2); with L, W the extents along x_G, y_G:
# p1|p2 = L * (p_scale + p_span * a0|a1), r = r_span * L * a2, origin of {G} at the
# extents' mid-points + offset_span * (L * a3, W * a4).
env:
  grasp_rotation: 1.5707963267948966   # rad
  prior:
    p_scale: 0.94
    p_span: 0.4
    r_span: 0.5
    offset_span: 0.25
  collision_penalty: 0.05       # reward when a pin lands on the object's top face
  # How an action is executed for its reward and for validation (fourpin.learn.action):
  # physical = the close simulated on the fixed-gripper PyBullet rig (~0.06 s), Eq. 5 on
  # the pose it reaches, success = all four pins touch; analytic = frictionless settle
  # (agrees with the cell's close for only 70 % of perturbed policy grasps; the rig 87 %)
  execution: physical
  max_scorers: 256              # GraspScorers kept per env (LRU; ~9 MB each)

ppo:                            # the paper's hyper-parameters (Sec. 4.3) + SB3 defaults
  buffer_size: 512              # rollout buffer, all envs together (n_steps = 512 / n_envs)
  batch_size: 64
  net_arch: [256, 256]          # actor and critic, two hidden layers each
  clip_range: 0.2
  learning_rate: 3.0e-4
  n_epochs: 10
  gamma: 0.99                   # irrelevant: one step per episode
  ent_coef: 0.0
  log_std_init: -2.5            # initial exploration std 0.08 around the prior (SB3: 0)
  total_episodes: 200000        # = timesteps (one step per episode)
  n_envs: 2
  vec_env: subproc              # dummy | subproc (measured: subproc 1.4x faster here)
  checkpoint_every: 4096        # episodes between atomic checkpoints
  run_dir: runs/policy          # checkpoint, TensorBoard logs, progress.csv
  # early stopping (fourpin.learn.validation): every checkpoint is scored on validation
  # views (training_set(objects, skip=pool): unseen in training, not the test set);
  # the best becomes `out`
  validation:
    objects: 100
    poses_per_object: 2
    seed: 7
  out: models/policy.zip
  threads: 1
  seed: 3

# Distillation (fourpin.learn.distill, `fourpin distill-policy`): the learned method's aimed
# grasps, where they stay near the actor's own proposal, are taught back to the actor, so
# that the plain policy aims too. Chosen on validation objects (docs/learning.md).
distill:
  objects: 20000                # one view each of training objects 0..: the pool's first
  seed: 1000                    # view poses of the chunk from object k: seed + k
  window: 0.1                   # normalised: |aim - proposal| in p1, p2, theta (0.1 = 9 deg)
  epochs: 60
  batch_size: 256
  lr: 2.0e-4
  val_fraction: 0.1             # held out for the loss curve
  fit_seed: 0

evaluate:
  poses_per_object: 5           # random view poses per held-out object
  seed: 4

# The learned method's aim (fourpin.learn.policy.GraspPolicy.plan): the actor proposes a
# setting (p1, p2, r) in each turn of the canonical frame; the deepest verified
# form-closure valley over them, on the contour seen in the same image
# (fourpin.planner.aim), is where the grasp goes. Chosen on validation objects
# (docs/learning.md, "Aiming at the valley bottom").
aim:
  turns: [0.0]                      # rad, added to the canonical frame's angle
  # m: a shallower best valley asks for the fallback proposals too (validation views,
  # closed at the aimed pose on the frictionless rig: 83 % certified below 1 mm, 99 % above)
  good_depth: 0.001
  # rad, proposed in only where `turns` gave no good valley (the planning time's tail)
  fallback_turns: [3.141592653589793, 0.1, -0.1, 3.241592653589793, 3.041592653589793,
                   1.5707963267948966, -1.5707963267948966]
  gamma_step_deg: 2.0               # silhouette tables of the seen contour (coarser than
  du: 0.0005                        # the planner's 1 deg x 0.25 mm: the search is local)
  # where no proposal has a valley at all, the synthetic planner searches the seen contour
  planner_fallback: true
  # m: it also searches where the best aimed valley is shallower than this, and the
  # deeper of the two is taken (0: only where there is none). Chosen on the validation
  # families (docs/learning.md, "Robust valleys"): 45/50 certified against 41/50 with 0.
  planner_below: 0.001
