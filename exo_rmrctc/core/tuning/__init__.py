"""The sampled loops in discrete time: their stability over a workspace, and the gains and
observer bandwidth designed against it."""
