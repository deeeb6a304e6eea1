"""Learning pipeline: dataset of top views, convolutional VAE, grasp env, PPO, inference."""
