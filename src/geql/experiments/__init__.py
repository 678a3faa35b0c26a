"""Experiments: the paper's figures as specs, run by local or Ray workers, stored and reported.

``specs`` (what a figure is), ``layout`` (the names of a results folder's columns and files),
``trials`` (what a worker runs), ``runner`` and ``backends`` (how trials are scheduled), ``store``
(the results folder), ``stats``, ``claims``, ``plots`` and ``report`` (what is made of it),
``cli`` (``geql run | report | reproduce | list``). Kept free of imports here: workers import
``geql.experiments.trials`` and must not pull in PyArrow.
"""
