"""Helpers for 'GANs for generating novel policies and rewards in RL', re-implemented.

Stage 1: ``maps`` (map generator), ``envs`` (gymnasium environment and batched twin),
``qlearning`` (batched tabular Q-learning and its per-task reference), ``rewards``
(reward regression), ``policies`` (following policies), ``collection`` (the dataset).
Stage 2: ``gans`` (reward and policy GANs), ``gan_metrics`` (their evaluation),
``gan_findings`` (notebooks 02/03's computed statements).
Stage 3: ``reward_experiment`` (reward warm-start protocol and runs table), ``reward_goals``
(its goals and starts), ``reward_tables`` (its tables and paired tests), ``reward_seeds``
(across reward generators and GAN seeds), ``reward_findings`` (its computed statements and
README section); ``a2c`` (the actor-critic's settings and batched runs), ``a2c_kernel`` (its compiled learner), ``a2c_experiment`` (A2C warm-start
protocol and runs table), ``a2c_analysis`` (its map-level inference), ``a2c_findings`` (its
computed statements). ``dissertation`` holds the tables as printed.
Beyond the dissertation: ``conditional*`` (notebook 06, task-conditioned generators),
``latent_search``, ``regularised``, ``generators_in_use``, ``latent_plots`` (notebook 07),
``sweeps``, ``seed_sweeps``, ``sweep_plots`` (notebook 08, Dask sweeps).
Shared: ``stats`` (map-level statistics), ``plots``, ``artifacts`` (atomic artifact I/O),
``paths``, ``jit`` (numba), ``tf_setup`` (quiet, deterministic TensorFlow), ``params`` (the
rules of every notebook parameter), ``progress`` (bars over steps that report nothing),
``pipeline`` (papermill profiles, failures and signals), ``report`` (the README's results section).
"""
