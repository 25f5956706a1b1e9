DROP VIEW keqa.memory_run_states;
DROP FUNCTION keqa.memory_run_progress_lost(text, bigint), keqa.memory_run_locked(bigint),
              keqa.memory_run_unlock(bigint), keqa.memory_run_try_lock(bigint);
