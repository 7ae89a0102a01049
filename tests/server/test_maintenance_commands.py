"""rams-server's maintenance subcommands (token add|list|revoke, backup, migrate) as an operator runs them: on the
options layer every program shares, so a bad option or value is refused with exit status 2 and a message that
names it, --help prints the usage, and nothing is written to the database by a refused command."""
import json
import os
import sqlite3
import subprocess
import sys
import tempfile

SERVER = os.environ["RAMS_SERVER"]
failures = []


def run(*args, expect):
    result = subprocess.run([SERVER, *args], capture_output=True, text=True, timeout=30)
    if result.returncode != expect:
        failures.append(f"{' '.join(args)} -> exit {result.returncode}, expected {expect}: {result.stderr.strip()}")
    return result


def check(condition, message):
    if not condition:
        failures.append(message)


with tempfile.TemporaryDirectory() as directory:
    db = os.path.join(directory, "rams.db")
    # GIVEN a fresh database made by migrate
    run("migrate", "--db", db, expect=0)
    check(os.path.exists(db), "migrate made no database")

    # WHEN tokens are added, listed and revoked THEN each answers as documented
    added = run("token", "add", "--role", "operator", "--name", "alice", "--db", db, expect=0)
    check(len(added.stdout.strip()) >= 32, f"token add printed {added.stdout!r}, not a token")
    run("token", "add", "--role=gateway", "--name=hangar-gw-1", f"--db={db}", expect=0)
    listed = json.loads(run("token", "list", "--db", db, expect=0).stdout)
    names = sorted(token["name"] for token in listed)
    check(names == ["alice", "hangar-gw-1"], f"token list names {names}")
    check(all(added.stdout.strip() not in json.dumps(token) for token in listed), "token list shows a token")
    alice = next(token["id"] for token in listed if token["name"] == "alice")
    run("token", "revoke", str(alice), "--db", db, expect=0)
    run("token", "revoke", str(alice), "--db", db, expect=1)  # no active token with that id any more

    # WHEN options or values are wrong THEN exit 2, the message names what was wrong, nothing is stored
    refused = [
        (["token", "add", "--role", "pilot", "--db", db], "--role"),
        (["token", "add", "--role", "gateway", "--name", "gw 1", "--db", db], "--name"),
        (["token", "add", "--role", "viewer", "--colour", "red", "--db", db], "--colour"),
        (["token", "add", "--role", "viewer", "stray", "--db", db], "stray"),
        (["token", "revoke", "seven", "--db", db], "seven"),
        (["token", "revoke", "--db", db], "token id"),
        (["token", "rename", "--db", db], "rename"),
        (["backup", "--db", db], "--to"),
        (["migrate", "--db"], "--db"),
    ]
    for args, named in refused:
        result = run(*args, expect=2)
        check(named in result.stderr, f"{' '.join(args)}: the message {result.stderr.strip()!r} does not name {named!r}")
    after = json.loads(run("token", "list", "--db", db, expect=0).stdout)
    check(len(after) == len(listed), f"refused commands changed the tokens: {len(listed)} -> {len(after)}")

    # WHEN a backup is taken THEN it is a complete database with the same tokens
    copy = os.path.join(directory, "copy.db")
    run("backup", "--to", copy, "--db", db, expect=0)
    with sqlite3.connect(copy) as connection:
        check(connection.execute("PRAGMA integrity_check").fetchone()[0] == "ok", "the backup fails integrity_check")
    check(len(json.loads(run("token", "list", "--db", copy, expect=0).stdout)) == len(after), "backup lost tokens")

    # WHEN --help is asked of each subcommand THEN its usage is printed and nothing else happens
    for args in (["token", "add"], ["token", "list"], ["token", "revoke"], ["backup"], ["migrate"]):
        result = run(*args, "--help", expect=0)
        check(result.stdout.startswith("usage: rams-server " + " ".join(args)), f"{args} --help: {result.stdout[:80]!r}")

for failure in failures:
    print("FAIL", failure)
print("maintenance commands:", "failed" if failures else "passed")
sys.exit(1 if failures else 0)
