"""The node graph as processes: the launcher behind `exo-rmrctc run`."""
