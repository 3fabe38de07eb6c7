"""Generators: ``gans`` (the reward and policy GANs: settings, models, training, sampling),
``conditional`` (the task-conditioned GAN and VAE and the supervised map-to-policy networks: their
settings, networks and sampling), ``conditional_training`` (their train steps and fitting), ``trunks``
(their convolutional trunks: fully convolutional and value iteration), ``losses`` (their losses) and
``keras_io`` (byte-stable .keras archives)."""
