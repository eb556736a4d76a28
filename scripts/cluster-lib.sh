# Functions shared by scripts/cluster.sh and scripts/cluster-test.sh (source it; bash).
#
# A cluster is N `voxcast serve` replicas on loopback ports sharing one volume store, and nginx
# (Debian's package, run as the current user with its own prefix in $CLUSTER_RUN, no system
# service) in front:
# - `hash $volume_key consistent`: the volume of `?volume=`, else of the `X-Voxcast-Volume`
#   header (the viewer sets it on POST /api/render), else of the path /api/volumes/{id}...; a
#   request naming no volume goes to a random replica. So each volume's Levoy RGBO cache and
#   `quality=auto` features stay warm on one replica.
# - `proxy_next_upstream error timeout http_502 http_503 http_504`: a GET (or HEAD) whose
#   replica refuses the connection, dies mid-request or sheds load is retried on the next one;
#   nginx never retries a POST (`non_idempotent` is not set).
# - Health: open-source nginx has no active health checks (`health_check` is NGINX Plus), so it
#   is passive: `max_fails=1 fail_timeout=2s` takes a replica out for 2 s after a failed request,
#   then tries it again. The scripts poll each replica's /healthz themselves.
# - Metrics stay per replica: nginx answers /metrics with 404 and the list of replica
#   addresses; Prometheus scrapes each replica directly (one static target per port).
#
# Variables: CLUSTER_RUN (folder of configs, logs, pids), CLUSTER_STORE (the shared store),
# CLUSTER_PORT (nginx), CLUSTER_BASE (replica i listens on CLUSTER_BASE + i), CLUSTER_BIN,
# CLUSTER_ARGS (extra `voxcast serve` arguments, an array).

: "${CLUSTER_BIN:=target/release/voxcast}"
: "${CLUSTER_PORT:=8080}"
: "${CLUSTER_BASE:=18180}"
if [ -z "${CLUSTER_ARGS+x}" ]; then CLUSTER_ARGS=(); fi

replica_port() { echo $((CLUSTER_BASE + $1)); }

# start_replica I: starts replica I (1-based) in the background; its pid in $CLUSTER_RUN/replica-I.pid.
start_replica() {
  local i=$1 port
  port=$(replica_port "$i")
  "$CLUSTER_BIN" serve --addr "127.0.0.1:$port" --store "$CLUSTER_STORE" "${CLUSTER_ARGS[@]}" \
    >>"$CLUSTER_RUN/replica-$i.log" 2>&1 &
  echo $! >"$CLUSTER_RUN/replica-$i.pid"
}

# wait_healthy PORT [SECONDS]: waits until http://127.0.0.1:PORT/healthz answers 200.
wait_healthy() {
  local port=$1 tries=$((${2:-30} * 10))
  for _ in $(seq "$tries"); do
    if curl -fsS -o /dev/null "http://127.0.0.1:$port/healthz" 2>/dev/null; then return 0; fi
    sleep 0.1
  done
  echo "replica on port $port did not become healthy" >&2
  return 1
}

# kill_replica I [SIGNAL]: stops replica I (default SIGKILL: a crash, no graceful shutdown).
kill_replica() {
  local pid
  pid=$(cat "$CLUSTER_RUN/replica-$1.pid")
  kill "-${2:-KILL}" "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
}

# write_nginx_conf N BALANCE: BALANCE is `consistent` (hash on the volume) or `round-robin`.
write_nginx_conf() {
  local n=$1 balance=$2 i servers="" targets=""
  for i in $(seq "$n"); do
    servers+="    server 127.0.0.1:$(replica_port "$i") max_fails=1 fail_timeout=2s;"$'\n'
    targets+="127.0.0.1:$(replica_port "$i")/metrics "
  done
  local hash="hash \$volume_key consistent;"
  [ "$balance" = consistent ] || hash="# round-robin (the default balancing)"
  local user=""
  # As root, nginx would switch its workers to `nobody`, who cannot write this prefix.
  [ "$(id -u)" = 0 ] && user="user root;"
  mkdir -p "$CLUSTER_RUN/tmp"
  cat >"$CLUSTER_RUN/nginx.conf" <<EOF
# Written by scripts/cluster-lib.sh ($balance, $n replicas).
$user
worker_processes 1;
daemon off;
pid $CLUSTER_RUN/nginx.pid;
error_log $CLUSTER_RUN/nginx-error.log warn;
events { worker_connections 1024; }
http {
    log_format upstream '\$msec \$status \$request_time "\$upstream_addr" "\$upstream_status" "\$request"';
    access_log $CLUSTER_RUN/nginx-access.log upstream;
    client_body_temp_path $CLUSTER_RUN/tmp/body;
    proxy_temp_path $CLUSTER_RUN/tmp/proxy;
    fastcgi_temp_path $CLUSTER_RUN/tmp/fastcgi;
    uwsgi_temp_path $CLUSTER_RUN/tmp/uwsgi;
    scgi_temp_path $CLUSTER_RUN/tmp/scgi;
    # Uploads: as large as the replicas take (--max-body-mb 256 by default).
    client_max_body_size 256m;

    # The volume a request is about: ?volume=, else the X-Voxcast-Volume header, else the id
    # in /api/volumes/{id}[/data]; none: a random replica.
    map \$uri \$path_volume {
        ~^/api/volumes/(?<pv>[A-Za-z0-9-]+) \$pv;
        default "";
    }
    map "\$arg_volume|\$http_x_voxcast_volume|\$path_volume" \$volume_key {
        ~^(?<qv>[^|]+)\| \$qv;
        ~^\|(?<hv>[^|]+)\| \$hv;
        ~^\|\|(?<iv>.+)\$ \$iv;
        default \$request_id;
    }

    upstream voxcast {
        $hash
$servers        keepalive 16;
    }

    server {
        listen 127.0.0.1:$CLUSTER_PORT;
        location / {
            proxy_pass http://voxcast;
            proxy_http_version 1.1;
            proxy_set_header Connection "";
            proxy_set_header Host \$host;
            proxy_connect_timeout 1s;
            proxy_read_timeout 60s;
            proxy_next_upstream error timeout http_502 http_503 http_504;
            proxy_next_upstream_tries 3;
            proxy_next_upstream_timeout 15s;
            proxy_buffering on;
            add_header X-Voxcast-Replica \$upstream_addr always;
        }
        # Metrics are per replica: scrape each of them, not the balancer.
        location = /metrics {
            default_type text/plain;
            return 404 "scrape each replica: $targets\n";
        }
    }
}
EOF
}

# start_nginx: runs nginx on $CLUSTER_RUN/nginx.conf in the background (pid in nginx.pid).
start_nginx() {
  nginx -t -q -p "$CLUSTER_RUN" -c "$CLUSTER_RUN/nginx.conf"
  nginx -p "$CLUSTER_RUN" -c "$CLUSTER_RUN/nginx.conf" >>"$CLUSTER_RUN/nginx-error.log" 2>&1 &
  echo $! >"$CLUSTER_RUN/nginx.master"
  wait_healthy "$CLUSTER_PORT" 10
}

# reload_nginx: re-reads nginx.conf (after write_nginx_conf), no dropped connections.
reload_nginx() {
  nginx -p "$CLUSTER_RUN" -c "$CLUSTER_RUN/nginx.conf" -s reload 2>>"$CLUSTER_RUN/nginx-error.log"
  sleep 0.5
}

# stop_cluster N: stops nginx and the N replicas (by the pids this script recorded).
stop_cluster() {
  local n=$1 i pid
  if [ -f "$CLUSTER_RUN/nginx.master" ]; then
    pid=$(cat "$CLUSTER_RUN/nginx.master")
    kill -QUIT "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  fi
  for i in $(seq "$n"); do
    [ -f "$CLUSTER_RUN/replica-$i.pid" ] && kill_replica "$i" TERM
  done
}
