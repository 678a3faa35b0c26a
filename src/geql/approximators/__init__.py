"""Q-function approximators: the GEQL booster and the paper's baselines."""
