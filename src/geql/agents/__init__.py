"""Agents: Algorithm 1's Q-learning loop (any approximator, any explorer) and RMax."""
