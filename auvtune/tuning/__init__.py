"""Tuning: the genetic algorithm (DEAP is imported only here), its genes and constraints,
and a tuning run end to end (pure: returns data, writes only when asked)."""
