-- The role generated programs run as (keqa.synth.executor): it reads every table and view of keqa
-- and may write nothing. Roles belong to the whole server, and several keqa databases may share it.
-- depends: 0007_scene_graph

DO $$
BEGIN
    IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'keqa_reader') THEN
        CREATE ROLE keqa_reader NOLOGIN;
    END IF;
EXCEPTION
    WHEN duplicate_object OR unique_violation THEN
        NULL;  -- another keqa database on this server created it at the same moment
    WHEN insufficient_privilege THEN
        RAISE EXCEPTION 'keqa runs programs as the role keqa_reader, and % may not create it: ask an '
                        'administrator to run CREATE ROLE keqa_reader NOLOGIN; GRANT keqa_reader TO %',
                        current_user, current_user;
END
$$;

-- The executor runs SET ROLE keqa_reader: a user who is no superuser needs to be a member.
-- (From PostgreSQL 16 on, only a role's creator or a holder of its ADMIN option may grant it.)
DO $$
BEGIN
    IF NOT (SELECT rolsuper FROM pg_roles WHERE rolname = current_user)
       AND NOT pg_has_role(current_user, 'keqa_reader', 'MEMBER') THEN
        EXECUTE format('GRANT keqa_reader TO %I', current_user);
    END IF;
EXCEPTION
    WHEN insufficient_privilege THEN
        RAISE EXCEPTION 'keqa runs programs as the role keqa_reader, and % is no member of it and may not '
                        'grant it: ask an administrator to run GRANT keqa_reader TO %', current_user, current_user;
END
$$;

-- Reads are harmless, so all of keqa (the functions programs call read tables as well as views);
-- and the tables later steps create, by default. EXECUTE on functions is PUBLIC's already.
GRANT USAGE ON SCHEMA keqa TO keqa_reader;
GRANT SELECT ON ALL TABLES IN SCHEMA keqa TO keqa_reader;
ALTER DEFAULT PRIVILEGES IN SCHEMA keqa GRANT SELECT ON TABLES TO keqa_reader;
