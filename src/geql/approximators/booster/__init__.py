"""``booster``: GEQL's incremental gradient-boosted Q-function (paper section 3.2, Eq. 2).

Algorithm 1 as written: after every episode one small regression tree ``h`` is fit to that
episode's TD residuals ``y_i - Q(s_i, a_i)`` with ``y_i = r_i + gamma * max_a' Q(s_{i+1}, a')``
and added as ``Q <- Q + alpha_t h``; the episode's data is then discarded. That is
:class:`BoostedQ` under :class:`BoosterParams`' defaults, what the ``paper`` preset builds; the
other parameters (each documented where it is declared) change what each tree sees, what the
targets read and how large the model may grow.

The parts, each with one job:

- :mod:`~geql.approximators.booster.params`: the hyperparameters, declared and validated once;
- :mod:`~geql.approximators.booster.model`: :class:`BoostedQ`, reading Q and the update's rounds;
- :mod:`~geql.approximators.booster.targets`: TD targets and the frozen target's schedule;
- :mod:`~geql.approximators.booster.cache`: Q and the frozen target on the buffered rows, moved by
  each new tree alone;
- :mod:`~geql.approximators.booster.rows`: the rows each tree is fit to, with their sorts or bins;
- :mod:`~geql.approximators.booster.distill`: the bounded model of long runs;
- :mod:`~geql.approximators.booster.persistence`: the learned state as named arrays.
"""

from geql.approximators.booster.model import BoostedQ
from geql.approximators.booster.params import ACTION_ENCODINGS, BoosterParams
from geql.approximators.booster.targets import n_step_targets

__all__ = ["ACTION_ENCODINGS", "BoostedQ", "BoosterParams", "n_step_targets"]
