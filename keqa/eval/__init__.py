"""Evaluation: program synthesis and the baselines on the dataset's questions."""
