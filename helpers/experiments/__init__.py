"""What each notebook's protocol reuses or needs unit-tested, once its loop lives in the notebook:
``collection`` (01: the task dataset), ``gan_eval`` (02, 03: the GANs' metrics and baselines),
``reward`` (04: the reward warm start), ``a2c`` (05: the A2C warm start), ``conditional`` (06: the
task-conditioned generators), ``in_use`` (07: the generators in use), ``regulariser`` (07: the
discriminator-regularised A2C runs) and ``seed_sweeps`` (08: the sweep units and their map-level
statistics)."""
