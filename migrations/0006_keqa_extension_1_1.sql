-- The keqa extension 1.1: adds the spatial predicates over boxes and voxels.
-- depends: 0005_dataset

ALTER EXTENSION keqa UPDATE TO '1.1';
