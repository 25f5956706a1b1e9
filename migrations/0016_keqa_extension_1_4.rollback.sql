DROP VIEW keqa.memory_voxels_occupied;
ALTER EXTENSION keqa UPDATE TO '1.3';
