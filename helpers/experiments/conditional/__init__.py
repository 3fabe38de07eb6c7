"""Notebook 06, generators that know the task: ``data`` (training sets of collected tasks, the
BFS-optimal policies, task planes), ``metrics`` (held-out evaluation: solve alone, any of k, safe
states, diversity, routes, how walks fail; paired comparisons with Holm; nearest-neighbour policies)
and ``protocol`` (the model roster with its same-build baselines, the baselines' registry, scoring
one source, saving the models, timings); and ``world_sources``, the warm-start sources notebook 10 saves per
world for notebook 11."""
