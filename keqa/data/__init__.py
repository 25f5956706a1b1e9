"""Finding and reading the source data: AI2-THOR scenes and ConceptNet subsets."""
