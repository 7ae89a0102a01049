#!/usr/bin/env bash
# A PostgreSQL cluster of the tests' own: pg_cluster.sh start DIR | stop DIR | halt DIR | resume DIR.
# start: initdb in DIR/data and a postmaster listening only on a unix socket in DIR (no TCP port, so it meets no
# other cluster, such as Debian's "main" on 5432), run as nobody because the postmaster refuses root; prints the
# libpq URI. stop: stops it and removes DIR. Binaries come from PG_BIN (default Debian's postgresql-15); missing
# ones are an error, never a skip (./rams setup installs postgresql-15). halt: stops the postmaster at once, as a
# crash would (every connection ends), keeping DIR; resume: starts it again on the same data (crash recovery).
set -euo pipefail
action=${1:?usage: pg_cluster.sh start|stop|halt|resume DIR}
dir=${2:?usage: pg_cluster.sh start|stop|halt|resume DIR}
bin=${PG_BIN:-/usr/lib/postgresql/15/bin}

as_owner() {
  if [[ $(id -u) -eq 0 ]]; then
    setpriv --reuid=nobody --regid=nogroup --clear-groups -- "$@"
  else
    "$@"
  fi
}

stop() {
  if [[ -f $dir/data/postmaster.pid ]]; then
    as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >/dev/null 2>&1 || true
  fi
  rm -rf "$dir"
}

launch() {
  # Durability is not under test in the tests: fsync off keeps many small transactions fast on a shared CI disk.
  # PG_CLUSTER_DURABLE=1 (the benchmarks) keeps PostgreSQL's defaults.
  local fast="-c fsync=off -c synchronous_commit=off -c full_page_writes=off"
  [[ ${PG_CLUSTER_DURABLE:-0} == 1 ]] && fast=""
  as_owner "$bin/pg_ctl" -D "$dir/data" -l "$dir/postgres.log" -w -t 60 \
    -o "-c listen_addresses='' -c unix_socket_directories='$dir' $fast -c max_connections=200" \
    start >/dev/null || { cat "$dir/postgres.log" >&2; exit 1; }
}

case $action in
  start)
    for tool in initdb pg_ctl postgres; do
      [[ -x $bin/$tool ]] || { echo "pg_cluster.sh: $bin/$tool is missing: run ./rams setup (postgresql-15)" >&2; exit 1; }
    done
    stop
    mkdir -p "$dir"
    [[ $(id -u) -eq 0 ]] && chown nobody:nogroup "$dir"
    as_owner "$bin/initdb" -D "$dir/data" -U rams --auth=trust -E UTF8 --no-locale >"$dir/initdb.log" 2>&1 ||
      { cat "$dir/initdb.log" >&2; exit 1; }
    launch
    echo "postgresql:///postgres?host=$dir&user=rams"
    ;;
  stop) stop ;;
  halt) as_owner "$bin/pg_ctl" -D "$dir/data" -m immediate -w stop >/dev/null ;;
  resume) launch ;;
  *) echo "pg_cluster.sh: unknown action '$action' (start or stop)" >&2; exit 2 ;;
esac
