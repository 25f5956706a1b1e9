ALTER EXTENSION keqa UPDATE TO '1.1';
DROP VIEW keqa.scene_graph_relations;
DROP VIEW keqa.scene_graph_objects;
ALTER TABLE keqa.scene_objects DROP COLUMN placement;
DROP TABLE keqa.category_room_types;
DROP TABLE keqa.category_receptacles;
ALTER TABLE keqa.object_categories DROP COLUMN structural;
