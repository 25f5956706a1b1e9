"""The ConceptNet knowledge graph: import, sense filtering, type linking, export."""
