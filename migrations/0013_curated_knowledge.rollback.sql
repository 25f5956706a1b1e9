ALTER EXTENSION keqa UPDATE TO '1.2';
DROP TABLE keqa.knowledge_graph_curated;
DROP TABLE keqa.kg_curated_clauses;
