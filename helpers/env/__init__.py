"""The task: ``world`` (a map's side and hole count, and the states, reward layout and step caps that
follow), ``maps`` (the dynamic map generator, 8x8 by default, reachability), ``frozenlake`` (the gymnasium
environment, its batched numpy twin and the one ``N_STATES``/``N_ACTIONS``), ``policies`` (the policy
walk: does a policy reach G, solve the map) and ``rewards`` (one-hot (s, a, s') features and reward
regression)."""
