-- A fold adds tens of thousands of voxel and label rows, and their foreign keys looked each row up
-- again: the run for a voxel; the category and the voxel for a label. Those look-ups were 58% of a
-- voxel fold's time and 65% of a label fold's (EXPLAIN ANALYZE of one run's fold). What they
-- guarded holds as folds write: a fold's rows come from frames of the run (keqa.memory_frames
-- references the run's steps, which reference the run), a label's voxel is folded before it in the
-- same transaction, and a frame's categories are checked once, as the frame is written (below). A
-- run's voxels and labels are deleted with it, as the cascades did (issue 14, item 12).
-- depends: 0023_keqa_extension_1_9

ALTER TABLE keqa.memory_voxel_labels DROP CONSTRAINT memory_voxel_labels_run_id_key_fkey,
                                     DROP CONSTRAINT memory_voxel_labels_category_fkey;
ALTER TABLE keqa.memory_voxels DROP CONSTRAINT memory_voxels_room_id_run_id_fkey;

CREATE FUNCTION keqa.memory_run_deleted() RETURNS trigger
LANGUAGE plpgsql AS $$
BEGIN
    DELETE FROM keqa.memory_voxel_labels WHERE run_id = OLD.run_id;
    DELETE FROM keqa.memory_voxels WHERE run_id = OLD.run_id;
    RETURN OLD;
END
$$;

CREATE TRIGGER memory_run_deleted AFTER DELETE ON keqa.memory_runs
    FOR EACH ROW EXECUTE FUNCTION keqa.memory_run_deleted();

CREATE FUNCTION keqa.memory_frame_categories_known() RETURNS trigger
LANGUAGE plpgsql AS $$
DECLARE
    unknown text;
BEGIN
    SELECT c INTO unknown FROM unnest(NEW.categories) AS c
     WHERE NOT EXISTS (SELECT FROM keqa.object_categories o WHERE o.category = c) LIMIT 1;
    IF FOUND THEN
        RAISE foreign_key_violation USING
            MESSAGE = format('a frame of memory run %s names the category %L, which keqa.object_categories does not have',
                             NEW.run_id, unknown);
    END IF;
    RETURN NEW;
END
$$;

CREATE TRIGGER memory_frame_categories_known BEFORE INSERT OR UPDATE OF categories ON keqa.memory_frames
    FOR EACH ROW EXECUTE FUNCTION keqa.memory_frame_categories_known();
