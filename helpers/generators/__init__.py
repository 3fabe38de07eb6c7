"""Generators: ``gans`` (the reward and policy GANs: settings, models, training, sampling),
``conditional`` (the task-conditioned GAN and VAE and the supervised map-to-policy network) and
``keras_io`` (byte-stable .keras archives)."""
