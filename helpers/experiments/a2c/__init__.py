"""Notebook 05, the A2C warm start (tables 4.3, 4.4): ``protocol`` (the named settings as one table,
the arms and their warm policies, the per-run rows) and ``analysis`` (the tables and the map-level
inference: paired differences, sign-flip, stratified log-rank, Holm, divergence); and notebook 09's
``channels`` (the warm-start channels: sources, weights chosen on disjoint maps, tests, uptake)."""
