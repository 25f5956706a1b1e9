"""The embedded server's network face (issue 14.2): it listens on its socket only, and its
pg_hba.conf trusts no TCP connection."""

from __future__ import annotations

import psycopg


def test_the_embedded_server_listens_on_its_socket_only_and_trusts_no_tcp(db_url):
    with psycopg.connect(db_url) as conn:
        assert conn.execute("SHOW listen_addresses").fetchone()[0] == ""
        rules = conn.execute("SELECT type, auth_method FROM pg_hba_file_rules WHERE error IS NULL").fetchall()
    assert ("local", "trust") in rules
    tcp = [method for kind, method in rules if kind.startswith("host")]
    assert tcp and "trust" not in tcp, rules
