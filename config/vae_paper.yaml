# The paper's autoencoder configuration (Sec. 4.3): 120,000 top-view images of
# 256x256x3, latent 128. Runs with the same commands as config/learn.yaml, e.g.
#   fourpin dataset --config config/vae_paper.yaml
#   fourpin train-vae --config config/vae_paper.yaml
# (about 23.6 GB of images and ~20x slower per image than 64x64 on this CPU).
seed: 0

dataset:
  path: data/dataset_256.npy
  n_images: 120000
  n_objects: 1000
  renderer: model
  canonical: true
  crop: 0.096
  image_size: 256
  seed: 1

# The PPO env's pool (same camera and observation as the dataset): more objects than the
# VAE needed, so that the policy cannot memorise shapes. `fourpin dataset --pool`.
pool:
  path: data/pool_256.npy
  n_images: 30000
  n_objects: 5000               # random_objects.training_set(5000): disjoint from test_set
  seed: 5

view:
  xy_jitter: 0.020
  gamma: [-3.141592653589793, 3.141592653589793]

vae:
  path: models/vae_256.pt
  run_dir: runs/vae_256
  image_size: 256
  latent_dim: 128
  base_channels: 16
  max_channels: 128
  beta: 1.0
  epochs: 12
  batch_size: 64
  lr: 1.0e-3
  val_fraction: 0.05
  threads: 2
  seed: 2

env:
  grasp_rotation: 1.5707963267948966
  prior:
    p_scale: 0.94
    p_span: 0.4
    r_span: 0.5
    offset_span: 0.25
  collision_penalty: 0.05
  max_scorers: 256              # GraspScorers kept per env (LRU; ~9 MB each)

ppo:
  buffer_size: 512
  batch_size: 64
  net_arch: [256, 256]
  clip_range: 0.2
  learning_rate: 3.0e-4
  n_epochs: 10
  gamma: 0.99
  ent_coef: 0.0
  log_std_init: -2.5            # initial exploration std 0.08 around the prior (SB3: 0)
  total_episodes: 200000
  n_envs: 2
  vec_env: dummy
  checkpoint_every: 10240
  run_dir: runs/policy_256
  out: models/policy_256.zip
  threads: 1
  seed: 3

evaluate:
  poses_per_object: 5
  seed: 4
