ALTER TABLE keqa.memory_voxel_labels DROP COLUMN seams;
