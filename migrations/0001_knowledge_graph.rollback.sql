DO $$
BEGIN
    -- The Cypher mirror of the graph (kg import makes it where Apache AGE is installed);
    -- dynamic SQL, since ag_catalog exists only with AGE.
    IF EXISTS (SELECT 1 FROM pg_extension WHERE extname = 'age') THEN
        IF EXISTS (SELECT 1 FROM pg_namespace WHERE nspname = 'keqa_kg') THEN
            EXECUTE $q$SELECT ag_catalog.drop_graph('keqa_kg', true)$q$;
        END IF;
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
