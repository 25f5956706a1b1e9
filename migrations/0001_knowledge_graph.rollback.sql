DO $$
BEGIN
    -- The Cypher mirror of the graph (kg import makes it where Apache AGE is installed).
    IF EXISTS (SELECT 1 FROM pg_extension WHERE extname = 'age')
       AND EXISTS (SELECT 1 FROM ag_catalog.ag_graph WHERE name = 'keqa_kg') THEN
        PERFORM ag_catalog.drop_graph('keqa_kg', true);
    END IF;
END $$;
DROP EXTENSION IF EXISTS keqa;
DROP VIEW keqa.knowledge_graph_relations_all;
DROP VIEW keqa.knowledge_graph_relations;
DROP TABLE keqa.category_isa_closure;
DROP TABLE keqa.category_entities;
DROP TABLE keqa.category_forms;
DROP TABLE keqa.object_categories;
DROP TABLE keqa.kg_rejected_edges;
DROP TABLE keqa.kg_edge_sources;
DROP TABLE keqa.kg_edges;
DROP TABLE keqa.kg_entities;
DROP TABLE keqa.kg_relations;
DROP SCHEMA keqa;
