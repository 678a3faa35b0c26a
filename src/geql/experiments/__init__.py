"""Experiments: the paper's figures as specs, run by local or Ray workers, stored and reported.

``specs`` (what a figure is; its fields checked by ``spec_fields``, its rules by ``spec_rules``),
``layout`` (the names of a results folder's columns and files), ``trials`` (what a worker runs),
``runner`` and ``backends`` (how trials are scheduled), ``store`` and ``trial_files`` (the
results folder), ``stats``, ``claims``, ``plots`` and the ``report`` package (what is made of
it), ``cli`` (``geql run | report | reproduce | list``). Kept free of imports here: workers
import ``geql.experiments.trials`` and must not pull in PyArrow.
"""
