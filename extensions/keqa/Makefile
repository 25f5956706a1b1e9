# The keqa extension for a system PostgreSQL (PGXS):
#   make install PG_CONFIG=/usr/lib/postgresql/15/bin/pg_config
#   make installcheck KEQA_REGRESS_DB=keqa_regress   (a database keqa has migrated and loaded:
#                                                    KEQA_DATABASE_URL=... keqa db migrate && keqa kg import)
# The current version's install script is built from ../../sql/ (one family of objects per file).
# The first release keeps its frozen script, keqa--1.0.sql; every later version is reached from it
# through the upgrade scripts (PostgreSQL follows the chain for CREATE EXTENSION ... VERSION too).
# To release a new version: write keqa--CUR--NEW.sql (and its way back) with what sql/ adds, and
# bump default_version in keqa.control.

EXTENSION = keqa
EXTVERSION = $(shell sed -n "s/^default_version *= *'\(.*\)'/\1/p" keqa.control)
SQL_SOURCES = $(sort $(wildcard ../../sql/*.sql))

DATA_built = keqa--$(EXTVERSION).sql
DATA = $(filter-out keqa--$(EXTVERSION).sql,$(wildcard keqa--*.sql))

REGRESS_DIR = ../../tests/regress
REGRESS = $(sort $(notdir $(basename $(wildcard $(REGRESS_DIR)/sql/*.sql))))
KEQA_REGRESS_DB ?= keqa_regress
KEQA_REGRESS_OUT ?= results
REGRESS_OPTS = --inputdir=$(REGRESS_DIR) --outputdir=$(KEQA_REGRESS_OUT) --use-existing
EXTRA_CLEAN = results regression.diffs regression.out

keqa--$(EXTVERSION).sql: $(SQL_SOURCES) keqa.control
	{ echo "-- keqa extension $(EXTVERSION), built from sql/ (do not edit here)"; \
	  echo '\echo Use "CREATE EXTENSION keqa" to load this file. \quit'; \
	  for f in $(SQL_SOURCES); do printf '\n-- ---- %s ----\n' $$(basename $$f); cat $$f; done; } > $@

PG_CONFIG ?= pg_config
PGXS := $(shell $(PG_CONFIG) --pgxs)
include $(PGXS)

# PGXS adds --dbname=$(CONTRIB_TESTDB) (set by its Makefile.global): the tests read a database
# keqa has migrated and loaded, not a fresh contrib_regression.
CONTRIB_TESTDB = $(KEQA_REGRESS_DB)
