-- Where two objects of one category meet: per voxel and category, the observations that lay on a
-- seam between two instances of it (perception that tells instances apart says where). Clustering
-- leaves seam voxels out, so drawers side by side are two objects, not one block.
-- depends: 0009_memory_progress

ALTER TABLE keqa.memory_voxel_labels ADD COLUMN seams integer NOT NULL DEFAULT 0;
