"""Notebook 04, the reward warm start (tables 4.1, 4.2): ``protocol`` (the arms, one repeat, the
per-repeat table), ``goals`` (where goals and starts go, the generator's sampler), ``tables`` (the
tables and paired comparisons, Holm over the stated family) and ``seeds`` (every generator of notebook
02: its manifest, one protocol run per generator, effects per seed and pooled)."""
