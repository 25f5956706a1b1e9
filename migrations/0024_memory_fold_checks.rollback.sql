-- The foreign keys again (every row checked as they are added), and the triggers that stood in for them gone.
DROP TRIGGER memory_frame_categories_known ON keqa.memory_frames;
DROP FUNCTION keqa.memory_frame_categories_known();
DROP TRIGGER memory_run_deleted ON keqa.memory_runs;
DROP FUNCTION keqa.memory_run_deleted();

ALTER TABLE keqa.memory_voxels ADD CONSTRAINT memory_voxels_room_id_run_id_fkey
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE CASCADE;
ALTER TABLE keqa.memory_voxel_labels
    ADD CONSTRAINT memory_voxel_labels_category_fkey FOREIGN KEY (category) REFERENCES keqa.object_categories,
    ADD CONSTRAINT memory_voxel_labels_run_id_key_fkey FOREIGN KEY (run_id, key) REFERENCES keqa.memory_voxels (run_id, key)
        ON DELETE CASCADE;
