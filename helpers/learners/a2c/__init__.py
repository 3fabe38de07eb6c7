"""The advantage actor-critic of section 4.2.3, compiled: ``train`` (the settings and the batched
entry point ``train_a2c``), ``nets`` (one learner's networks as flat weights: forward, backward, the
A2C gradient, SGD), ``kernel`` (one run's loop and the greedy solve check), ``regulariser`` (the
discriminator prior -lambda log D(pi) on the actor, its gradient compiled) and ``channels`` (the other
ways a warm policy enters: V-trace off-policy correction, the KL prior, distillation into the actor)."""
