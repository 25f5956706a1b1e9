"""The K-EQA dataset: question grammar, generator, balancing, splits."""
