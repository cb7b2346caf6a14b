"""The batched env against the ParallelEnv, step for step (:mod:`tests.vector.strategies`
draws the scenarios)."""
