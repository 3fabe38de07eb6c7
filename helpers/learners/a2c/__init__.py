"""The advantage actor-critic of section 4.2.3, compiled: ``train`` (the settings and the batched
entry point ``train_a2c``), ``nets`` (one learner's networks as flat weights: forward, backward, the
A2C gradient, SGD), ``kernel`` (one run's loop and the greedy solve check), ``numpy_update`` (one
update written out in numpy) and the warm-start channels, registered in ``channels``: ``offpolicy``
(V-trace), ``regulariser`` (the discriminator prior -lambda log D(pi), its gradient compiled), ``prior``
(the KL prior with its decay and resampling; distillation into the actor) and ``uptake`` (the recorded KL)."""
