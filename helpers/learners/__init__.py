"""Learners: ``qlearning`` (batched tabular Q-learning, compiled), ``latent_search`` (CMA-ES and random
search for a solving policy in a generator's latent space or over raw policies) and ``a2c`` (the
compiled advantage actor-critic)."""
