"""``geql tune``: hyperparameter search with Optuna over the components' declared parameters.

``space`` (the search space from the declarations and a space file), ``worker`` (what a
backend's task computes: no Optuna, no PyArrow), ``search`` (the ask-and-tell loop, pruning,
retries, resumption), ``folder`` (the run folder), ``report`` (best.toml, report.md,
summary.json) and ``api`` (:func:`tune`, :func:`plan_study`). Optuna, the ``tune`` extra, is
imported only inside the functions that use it.
"""

from geql.tuning.api import StudyPlan, TuneResult, check_seeds, plan_study, tune
from geql.tuning.space import Dimension, SearchSpace, build_space

__all__ = [
    "Dimension",
    "SearchSpace",
    "StudyPlan",
    "TuneResult",
    "build_space",
    "check_seeds",
    "plan_study",
    "tune",
]
