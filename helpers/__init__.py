"""Helpers for 'GANs for generating novel policies and rewards in RL', re-implemented.

The notebooks in ``notebooks/`` run the experiments; this package holds what they reuse or what
needs unit tests, in layers (highest first; a module imports only from its own layer or below,
checked by ``lint-imports``):

``run``          the pipeline, its stages, parameter rules, Dask sweeps, the README assembly
``plots``        figures
``experiments``  what is left of each notebook's protocol once its loop lives in the notebook
``generators``   the GANs and the task-conditioned generators
``learners``     tabular Q-learning, latent search, the compiled actor-critic
``env``          maps, the FrozenLake and its batched twin, the policy walk, reward features

and the leaves, which import nothing above them: ``markdown`` (tables, findings files, a claim from a
comparison record) and ``comparison`` (the one comparison record: paired difference, test, Holm, verdict), then
``artifacts`` (atomic I/O, which notebook makes which file), ``stats`` (map-level statistics),
``jit`` (numba), ``tf_setup`` (quiet, deterministic TensorFlow), ``parallel`` (Dask),
``dissertation`` (its printed tables), ``progress`` (progress bars), ``seeds`` (the named seed streams)
and ``paths``.
"""
