#!/usr/bin/env bash
# A 3-node nats-server cluster with JetStream of the tests' own: nats_cluster.sh start DIR | stop DIR.
# start: three nodes listening on 127.0.0.1 only, on ports free at the time (picked by the kernel, so parallel
# runs and other tests never clash), JetStream stores in DIR/nK/js; waits (bounded) until every node reports
# healthy with JetStream and both of its routes; writes DIR/urls (the client URLs, comma-separated, for
# rams-server --nats) and prints it. Node K's pid is in DIR/nK.pid and its client URL is line K of DIR/url_list
# (a test may kill -9 one). stop: kills every node, waits for them (bounded) and removes DIR.
# The binary comes from NATS_SERVER (default Debian's /usr/sbin/nats-server); missing is an error, never a skip
# (./rams setup installs nats-server).
set -euo pipefail
action=${1:?usage: nats_cluster.sh start|stop DIR}
dir=${2:?usage: nats_cluster.sh start|stop DIR}
bin=${NATS_SERVER:-/usr/sbin/nats-server}
nodes=(1 2 3)

stop() {
  local pids=()
  for k in "${nodes[@]}"; do
    [[ -f $dir/n$k.pid ]] && pids+=("$(cat "$dir/n$k.pid")")
  done
  ((${#pids[@]})) && kill -TERM "${pids[@]}" 2>/dev/null || true
  # A node stopped with SIGTERM shuts down in well under a second; after 5 s it is killed.
  for _ in $(seq 50); do
    local alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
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
  local k=$1 monitor=$2
  curl -fsS --max-time 1 "http://127.0.0.1:$monitor/healthz" 2>/dev/null | grep -q '"ok"' || return 1
  [[ $(curl -fsS --max-time 1 "http://127.0.0.1:$monitor/routez" 2>/dev/null |
       /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["num_routes"])' 2>/dev/null) == 2 ]]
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
      "$bin" -c "$dir/n$k.conf" >"$dir/n$k.log" 2>&1 &
      echo "nats://127.0.0.1:${client[i]}" >>"$dir/url_list"
    done
    # Bounded: three nodes on loopback elect a JetStream meta leader in a few seconds.
    deadline=$((SECONDS + 30))
    for i in 0 1 2; do
      until healthy "${nodes[i]}" "${monitor[i]}"; do
        if ((SECONDS >= deadline)); then
          echo "nats_cluster.sh: node n${nodes[i]} not healthy within 30 s; its log:" >&2
          tail -20 "$dir/n${nodes[i]}.log" >&2
          stop
          exit 1
        fi
        sleep 0.1
      done
    done
    paste -sd, "$dir/url_list" >"$dir/urls"
    cat "$dir/urls"
    ;;
  stop) stop ;;
  *) echo "nats_cluster.sh: unknown action '$action' (start or stop)" >&2; exit 2 ;;
esac
