"""Notebook 06, generators that know the task: ``data`` (training sets of collected tasks, the
BFS-optimal policies, task planes), ``metrics`` (held-out evaluation: solve alone, any of k, safe
states, diversity, routes; nearest-neighbour policies) and ``protocol`` (the baselines' registry,
scoring one source, saving the models, timings)."""
