"""Simulation: scenarios and their disturbances, the batched closed-loop evaluator, integral
costs and step metrics."""
