DROP TABLE keqa.perceived_relations;
DROP TABLE keqa.perceived_objects;
DROP TABLE keqa.memory_voxel_labels;
DROP TABLE keqa.memory_voxels;
DROP TABLE keqa.memory_runs;
