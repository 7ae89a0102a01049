# `./rams demo`: the whole pipeline on one machine with simulated surfaces. Sourced by ./rams (uses log, die,
# cmd_setup). Layout under the data directory:
#   rams.db                 the server's database          operator.token, gateway-<n>.token (0600, kept across runs)
#   logs/<process>.log      each process's stdout+stderr   dev/<surface>                   stable pty links
#   gateway-<n>.outbox.sqlite                              the gateways' durable outboxes

demo_usage() {
  cat <<'USAGE'
usage: ./rams demo [--port N] [--data-dir DIR] [--no-setup] [--no-build]

Builds the release programs (rams-server, rams-gateway, rams-device-sim, ramsctl) and the dashboard, then runs
  rams-server on 127.0.0.1:PORT with its database in DIR,
  four rams-device-sim surfaces (left aileron, right aileron, elevator, rudder; each mounted differently,
  looping ground-test motion at real time) on pseudo-terminals linked under DIR/dev/,
  two rams-gateway processes (two surfaces each) with their outboxes in DIR,
names the devices through the REST API, calibrates each one that has no stored axis yet (a remote calibrate
command; the motion holds the three positions it needs) and prints the dashboard URL with the operator token.
Ctrl-C (or SIGTERM) stops every process cleanly; the data stays in DIR for the next run.

  --port N        HTTP port of the server (default 8080)
  --data-dir DIR  database, tokens, outboxes and logs (default ./data/demo)
  --no-setup      skip the Debian package check
  --no-build      use the programs already built in build/release (or $RAMS_BUILD_DIR)
  --help          this text
USAGE
}

# serial  display-name  hinge axis in B  seed  gateway
DEMO_SURFACES=(
  "RAMS-LAIL-0001|left aileron|0.1734,0.9835,-0.0523|11|1"
  "RAMS-RAIL-0002|right aileron|-0.1736,0.9848,0.0000|22|1"
  "RAMS-ELEV-0003|elevator|0.9962,0.0000,0.0872|33|2"
  "RAMS-RUDD-0004|rudder|0.0000,0.7071,0.7071|44|2"
)

DEMO_PIDS=()
DEMO_NAMES=()

demo_start() {  # name, command...: runs it in the background, output to logs/<name>.log
  local name=$1; shift
  "$@" >"$DEMO_DIR/logs/$name.log" 2>&1 &
  DEMO_PIDS+=($!)
  DEMO_NAMES+=("$name")
}

demo_stop_matching() {  # pattern: SIGTERM the processes whose name matches, wait up to 15 s, then SIGKILL
  local i pid deadline=$((SECONDS + 15)) stopping=()
  for i in "${!DEMO_PIDS[@]}"; do
    [[ ${DEMO_NAMES[i]} == $1 ]] || continue
    kill -TERM "${DEMO_PIDS[i]}" 2>/dev/null || true
    stopping+=("$i")
  done
  for i in "${stopping[@]}"; do
    pid=${DEMO_PIDS[i]}
    while kill -0 "$pid" 2>/dev/null && ((SECONDS < deadline)); do sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then
      log "demo: ${DEMO_NAMES[i]} (pid $pid) did not stop within 15 s: SIGKILL"
      kill -KILL "$pid" 2>/dev/null || true
    fi
    wait "$pid" 2>/dev/null || true
  done
}

demo_stop() {
  trap '' INT TERM
  log "demo: stopping ${#DEMO_PIDS[@]} processes"
  # Devices first (they flush what they queued), then the gateways (they commit and forward it), the server last.
  demo_stop_matching 'RAMS-*'
  demo_stop_matching 'gateway-*'
  demo_stop_matching 'server'
  log "demo: stopped; data and logs kept in $DEMO_DIR"
  exit 0
}

demo_token() {  # role file [name]: creates the token on first run, keeps it 0600 in the data directory
  local role=$1 file="$DEMO_DIR/$2" name=${3:-demo-$1}
  if [[ ! -s $file ]]; then
    (umask 077 && "$DEMO_BIN/server/rams-server" token add --role "$role" --name "$name" \
      --data-dir "$DEMO_DIR" 2>/dev/null >"$file.new") || die "could not create the $role token"
    mv "$file.new" "$file"
  fi
  chmod 600 "$file"
  head -n1 "$file"
}

demo_wait_for() {  # description seconds command...: polls until the command succeeds
  local what=$1 limit=$2 deadline; shift 2
  deadline=$((SECONDS + limit))
  until "$@" >/dev/null 2>&1; do
    ((SECONDS < deadline)) || die "demo: $what did not happen within $limit s (logs in $DEMO_DIR/logs)"
    sleep 0.2
  done
}

# The device only proposes an axis; the demo accepts it for the operator, as the Calibration tab would, unless it
# is weak (the ground test's stops make sound ones): a weak one waits there for "Accept anyway" or "Discard".
# Runs in the background and ends by itself.
demo_accept_when_proposed() {  # serial name
  local serial=$1 name=$2 deadline=$((SECONDS + 120)) device
  while ((SECONDS < deadline)); do
    device=$(curl -fsS -H "Authorization: Bearer $operator" "$base/api/v1/devices/$serial" 2>/dev/null) || device=""
    if grep -q '"state": *"proposed"' <<<"$device"; then
      if grep -q '"weak": *true' <<<"$device"; then
        log "demo: the calibration of '$name' is weak: see the Calibration tab (Accept anyway or Discard)"
      elif curl -fsS -o /dev/null -X POST -H "Authorization: Bearer $operator" -H 'Content-Type: application/json' \
        --data '{"args":{}}' "$base/api/v1/devices/$serial/commands/accept_calibration"; then
        log "demo: accepted the calibration of '$name' (its zero is its first calibration stop)"
      else
        log "demo: accepting the calibration of '$name' failed (see the Calibration tab)"
      fi
      return 0
    fi
    sleep 1
  done
  log "demo: no calibration result for '$name' within 120 s (logs in $DEMO_DIR/logs)"
}

cmd_demo() {
  local port=8080 setup=1 build=1
  DEMO_DIR=data/demo
  while (($#)); do
    case $1 in
      --port) port=${2:?--port needs a number}; shift 2 ;;
      --data-dir) DEMO_DIR=${2:?--data-dir needs a directory}; shift 2 ;;
      --no-setup) setup=0; shift ;;
      --no-build) build=0; shift ;;
      -h|--help) demo_usage; return 0 ;;
      *) demo_usage; die "demo: unknown option '$1'" ;;
    esac
  done
  [[ $port =~ ^[0-9]+$ ]] && ((port > 0 && port < 65536)) || die "demo: --port must be 1..65535, not '$port'"
  DEMO_BIN=$(readlink -f "${RAMS_BUILD_DIR:-build/release}")
  ((setup)) && cmd_setup
  if ((build)); then
    log "demo: configuring the release preset"
    cmake --preset release >/dev/null
    local targets=(rams-server rams-gateway rams-device-sim ramsctl)
    [[ -f web/CMakeLists.txt ]] && targets+=(web/all)
    log "demo: building ${targets[*]} (the first build takes several minutes)"
    cmake --build --preset release --target "${targets[@]}"
  fi
  local web_root=web/dist
  [[ -f $web_root/index.html ]] || log "demo: no dashboard in $web_root (web/ not built): REST and WebSocket only"

  mkdir -p "$DEMO_DIR/logs" "$DEMO_DIR/dev"
  DEMO_DIR=$(cd "$DEMO_DIR" && pwd)
  local base="http://127.0.0.1:$port" operator
  curl -fsS -o /dev/null "$base/healthz" 2>/dev/null && die "demo: port $port is already serving; use --port"
  operator=$(demo_token operator operator.token)
  # A gateway token speaks for the gateway id it is named after: one each.
  demo_token gateway gateway-1.token demo-gateway-1 >/dev/null
  demo_token gateway gateway-2.token demo-gateway-2 >/dev/null
  trap demo_stop INT TERM

  # Anonymous viewing on, for the demo only: any page on this machine may watch without the token.
  demo_start server "$DEMO_BIN/server/rams-server" --listen 127.0.0.1 --port "$port" --data-dir "$DEMO_DIR" \
    --web-root "$PWD/$web_root" --allow-anonymous-view
  demo_wait_for "the server answering on $base/healthz" 30 curl -fsS "$base/healthz"
  log "demo: server up on $base (log: $DEMO_DIR/logs/server.log); anonymous viewing is on for the demo (--allow-anonymous-view)"

  local surface serial name axis seed gw devices1=() devices2=()
  for surface in "${DEMO_SURFACES[@]}"; do
    IFS='|' read -r serial name axis seed gw <<<"$surface"
    demo_start "$serial" "$DEMO_BIN/device/sim/device/rams-device-sim" --serial "$serial" --axis "$axis" \
      --seed "$seed" --scenario ground-test --loop --settings "$DEMO_DIR/dev/$serial.settings" \
      --pty-link "$DEMO_DIR/dev/$serial"
    if ((gw == 1)); then devices1+=(--device "$DEMO_DIR/dev/$serial"); else devices2+=(--device "$DEMO_DIR/dev/$serial"); fi
  done
  demo_start gateway-1 "$DEMO_BIN/gateway/rams-gateway" --gateway_id demo-gateway-1 --server "ws://127.0.0.1:$port/ws/gateway" \
    --token_file "$DEMO_DIR/gateway-1.token" --outbox "$DEMO_DIR/gateway-1.outbox.sqlite" --outbox_sync normal "${devices1[@]}"
  demo_start gateway-2 "$DEMO_BIN/gateway/rams-gateway" --gateway_id demo-gateway-2 --server "ws://127.0.0.1:$port/ws/gateway" \
    --token_file "$DEMO_DIR/gateway-2.token" --outbox "$DEMO_DIR/gateway-2.outbox.sqlite" --outbox_sync normal "${devices2[@]}"

  for surface in "${DEMO_SURFACES[@]}"; do
    IFS='|' read -r serial name axis seed gw <<<"$surface"
    demo_wait_for "device $serial reaching the server" 60 curl -fsS -H "Authorization: Bearer $operator" \
      "$base/api/v1/devices/$serial"
    curl -fsS -o /dev/null -X PATCH -H "Authorization: Bearer $operator" -H 'Content-Type: application/json' \
      --data "{\"name\":\"$name\"}" "$base/api/v1/devices/$serial" || die "demo: naming $serial failed"
    log "demo: $serial is '$name' (axis $axis in B)"
    # A surface without a stored axis reads no angle: calibrate it remotely (Algorithm A1 on the device), the
    # ground-test motion holds the three positions it needs. The axis is kept in the device's settings file.
    if curl -fsS -H "Authorization: Bearer $operator" "$base/api/v1/devices/$serial" | grep -q '"axis": *null'; then
      curl -fsS -o /dev/null -X POST -H "Authorization: Bearer $operator" -H 'Content-Type: application/json' \
        --data '{"args":{},"timeout_ms":120000}' "$base/api/v1/devices/$serial/commands/calibrate" ||
        die "demo: starting the calibration of $serial failed"
      log "demo: calibrating '$name' from its first three stops (about 20 s; the dashboard shows the progress)"
      demo_accept_when_proposed "$serial" "$name" &
    fi
  done

  log "demo: running. Dashboard: $base/#token=$operator"
  log "demo: REST example: curl -H 'Authorization: Bearer $operator' $base/api/v1/devices"
  log "demo: logs in $DEMO_DIR/logs; Ctrl-C stops everything"
  local i
  while true; do
    for i in "${!DEMO_PIDS[@]}"; do
      kill -0 "${DEMO_PIDS[i]}" 2>/dev/null ||
        { log "demo: ${DEMO_NAMES[i]} exited (see $DEMO_DIR/logs/${DEMO_NAMES[i]}.log)"; demo_stop; }
    done
    sleep 1 &
    wait $! || true
  done
}
