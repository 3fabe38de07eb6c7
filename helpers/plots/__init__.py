"""Figures: ``core`` (maps, values, policy arrows, curves, survival: shared), ``gan`` (02, 03),
``reward`` (04), ``a2c`` (05), ``conditional`` (06), ``latent`` (07), ``sweeps`` (08) and ``channels``
(09)."""
