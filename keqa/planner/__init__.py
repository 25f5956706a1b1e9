"""The planner: the plan program's triplets into regions of memory (SQL), candidate viewpoints and their
gain (casting against memory), MCTS over viewpoint sequences, and the baselines beside it."""
