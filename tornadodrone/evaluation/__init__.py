"""Run any controller through a scenario in one batched world and compute the paper's metrics."""
