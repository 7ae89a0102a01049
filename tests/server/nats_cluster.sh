#!/usr/bin/env bash
# A 3-node nats-server cluster with JetStream of the tests' own: nats_cluster.sh start DIR | stop DIR | restart DIR K.
# start: three nodes listening on 127.0.0.1 only, on ports free at the time (picked by the kernel, so parallel
# runs and other tests never clash), JetStream stores in DIR/nK/js; waits (bounded) until every node reports
# healthy with JetStream and both of its routes; writes DIR/urls (the client URLs, comma-separated, for
# rams-server --nats) and prints it. Node K's pid is in DIR/nK.pid and its client URL is line K of DIR/url_list
# and its monitoring port line K of DIR/monitor_list (a test may kill -9 one). restart K: starts node K again
# (after such a kill) and waits until it is healthy. stop: kills every node, waits for them (bounded), removes DIR.
# NATS_CLUSTER_OWNER_PID (start): the cluster is stopped once that process is gone, whatever became of it.
# The binary comes from NATS_SERVER (default Debian's /usr/sbin/nats-server); missing is an error, never a skip
# (./rams setup installs nats-server).
set -euo pipefail
action=${1:?usage: nats_cluster.sh start|stop|restart DIR [K]}
dir=${2:?usage: nats_cluster.sh start|stop|restart DIR [K]}
bin=${NATS_SERVER:-/usr/sbin/nats-server}
nodes=(1 2 3)

alive() {  # a zombie (killed, not reaped yet by whoever adopted it) is not alive
  local state
  state=$(ps -o stat= -p "$1" 2>/dev/null) || return 1
  [[ -n $state && $state != Z* ]]
}

stop() {
  local pids=()
  for k in "${nodes[@]}"; do
    [[ -f $dir/n$k.pid ]] && pids+=("$(cat "$dir/n$k.pid")")
  done
  ((${#pids[@]})) && kill -TERM "${pids[@]}" 2>/dev/null || true
  # A node stopped with SIGTERM shuts down in well under a second; after 5 s it is killed.
  for _ in $(seq 50); do
    local alive=0
    for pid in "${pids[@]}"; do alive "$pid" && alive=1; done
    ((alive)) || break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
  rm -rf "$dir"
}

# Nine free loopback ports (client, cluster route, monitoring per node), all bound at once so none repeats.
free_ports() {
  /usr/bin/python3 - <<'EOF'
import socket
sockets = [socket.socket() for _ in range(9)]
for s in sockets:
    s.bind(("127.0.0.1", 0))
print(" ".join(str(s.getsockname()[1]) for s in sockets))
EOF
}

healthy() {  # node K: JetStream up (healthz) and routes to both other nodes
  local monitor
  monitor=$(sed -n "${1}p" "$dir/monitor_list")
  curl -fsS --max-time 1 "http://127.0.0.1:$monitor/healthz" 2>/dev/null | grep -q '"ok"' || return 1
  [[ $(curl -fsS --max-time 1 "http://127.0.0.1:$monitor/routez" 2>/dev/null |
       /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["num_routes"])' 2>/dev/null) == 2 ]]
}

start_node() { "$bin" -c "$dir/n$1.conf" >>"$dir/n$1.log" 2>&1 & }

# Bounded: three nodes on loopback elect a JetStream meta leader in a few seconds.
wait_healthy() {
  local deadline=$((SECONDS + 30))
  for k in "$@"; do
    until healthy "$k"; do
      if ((SECONDS >= deadline)); then
        echo "nats_cluster.sh: node n$k not healthy within 30 s; its log:" >&2
        tail -20 "$dir/n$k.log" >&2
        return 1
      fi
      sleep 0.1
    done
  done
}

case $action in
  start)
    [[ -x $bin ]] || { echo "nats_cluster.sh: $bin is missing: run ./rams setup (nats-server)" >&2; exit 1; }
    stop
    mkdir -p "$dir"
    read -r -a ports <<<"$(free_ports)"
    client=("${ports[@]:0:3}") route=("${ports[@]:3:3}") monitor=("${ports[@]:6:3}")
    routes=""
    for i in 0 1 2; do routes+="nats-route://127.0.0.1:${route[i]}, "; done
    : >"$dir/url_list"
    : >"$dir/monitor_list"
    for i in 0 1 2; do
      k=${nodes[i]}
      mkdir -p "$dir/n$k/js"
      cat >"$dir/n$k.conf" <<EOF
server_name: n$k
listen: 127.0.0.1:${client[i]}
http: 127.0.0.1:${monitor[i]}
pid_file: "$dir/n$k.pid"
jetstream { store_dir: "$dir/n$k/js", max_memory_store: 64MB, max_file_store: 256MB }
cluster { name: rams-test, listen: 127.0.0.1:${route[i]}, routes: [ ${routes%, } ] }
EOF
      echo "nats://127.0.0.1:${client[i]}" >>"$dir/url_list"
      echo "${monitor[i]}" >>"$dir/monitor_list"
      start_node "$k"
    done
    wait_healthy "${nodes[@]}" || { stop; exit 1; }
    # A test process that dies before its stop (a crash, a kill) must not leave the nodes running: with
    # NATS_CLUSTER_OWNER_PID set, a watcher of its own session stops the cluster once that process is gone.
    if [[ -n ${NATS_CLUSTER_OWNER_PID:-} ]]; then
      setsid bash -c 'while kill -0 "$1" 2>/dev/null; do sleep 1; done; if [[ -d $3 ]]; then "$2" stop "$3"; fi' \
        _ "$NATS_CLUSTER_OWNER_PID" "$(readlink -f "$0")" "$dir" </dev/null >/dev/null 2>&1 &
    fi
    paste -sd, "$dir/url_list" >"$dir/urls"
    cat "$dir/urls"
    ;;
  restart)
    k=${3:?usage: nats_cluster.sh restart DIR K}
    [[ -f $dir/n$k.conf ]] || { echo "nats_cluster.sh: no node n$k in $dir" >&2; exit 2; }
    if [[ -f $dir/n$k.pid ]] && alive "$(cat "$dir/n$k.pid")"; then
      echo "nats_cluster.sh: node n$k is running" >&2
    else
      start_node "$k"
    fi
    wait_healthy "${nodes[@]}"
    ;;
  stop) stop ;;
  *) echo "nats_cluster.sh: unknown action '$action' (start, stop or restart)" >&2; exit 2 ;;
esac
