"""Helpers for 'GANs for generating novel policies and rewards in RL', re-implemented.

Stage 1: ``maps`` (map generator), ``envs`` (gymnasium environment and batched twin),
``qlearning`` (batched tabular Q-learning and its per-task reference), ``rewards``
(reward regression), ``policies`` (following policies), ``collection`` (the dataset).
Stage 2: ``gans`` (reward and policy GANs), ``gan_metrics`` (their evaluation).
Stage 3: ``reward_experiment`` (reward warm start), ``a2c`` and ``a2c_experiment``
(A2C warm start). Shared: ``plots``, ``artifacts`` (atomic artifact I/O), ``paths``,
``tf_setup`` (quiet, deterministic TensorFlow), ``params`` (the rules of every notebook
parameter), ``progress`` (bars over steps that report nothing), ``pipeline`` (papermill
profiles, failures and signals), ``report`` (the README's results section).
"""
