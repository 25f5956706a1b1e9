DROP TABLE keqa.scene_relations;
DROP TABLE keqa.scene_objects;
DROP TABLE keqa.scene_rooms;
DROP TABLE keqa.scene_layouts;
