"""Helpers for 'GANs for generating novel policies and rewards in RL', re-implemented.

Modules: ``maps`` (map generator), ``envs`` (gymnasium environment and batched twin),
``qlearning`` (batched tabular Q-learning), ``rewards`` (reward regression),
``artifacts`` (atomic artifact I/O), ``plots`` (figures), ``pipeline`` (papermill runs).
"""
