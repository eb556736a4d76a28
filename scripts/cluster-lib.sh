# Functions shared by scripts/cluster.sh and scripts/cluster-test.sh (source it; bash).
#
# A cluster is N `voxcast serve` replicas on loopback ports sharing one volume store, and nginx
# (Debian's package, run as the current user with its own prefix in $CLUSTER_RUN, no system
# service) in front. The configuration's decisions, with the measurements behind them, are in
# docs/scale.md:
# - `hash $volume_key consistent`: the volume of the path /api/volumes/{id}..., else of
#   `?volume=`, else of the `X-Voxcast-Volume` header (the viewer sets it on POST /api/render);
#   a request naming no volume goes to a random replica. So each volume's Levoy RGBO cache and
#   `quality=auto` features stay warm on one replica.
# - The client's `X-Voxcast-Volume` is only a routing hint: nginx overwrites it with the volume
#   it routed on (`-` for none), and a replica refuses (400 `misrouted`) a request naming another
#   volume than that, so no header makes a replica load what a plain request would not.
# - `proxy_next_upstream error timeout invalid_header http_502 http_504`: a GET (or HEAD) whose
#   replica refuses the connection or dies mid-request is retried on the next one; nginx never
#   retries a POST it has sent (`non_idempotent` is not set). Not `http_503`: a 503 is a
#   replica shedding load on purpose (Retry-After), passed to the client as one server would;
#   counted as a failure it took replicas out of the ring and overloaded the others.
# - Health: open-source nginx has no active health checks (`health_check` is NGINX Plus), so it
#   is passive: `max_fails=1 fail_timeout=2s` takes a replica out for 2 s after a failed attempt
#   (a refused or reset connection, a timeout; never a 4xx or a 503), then tries it again. The
#   scripts poll each replica's /healthz themselves.
# - Refusals before the body is read reach the client intact: nginx buffers the whole body
#   (`proxy_request_buffering on`), refuses bodies past the replicas' `--max-body-mb` itself
#   (`client_max_body_size`, a JSON 413), and a replica answers an early refusal with
#   `Connection: close` and reads the rest of the body before closing (server/src/serve.rs).
#   Upstream keep-alive connections idle 5 s at most, below a replica's 10 s idle timeout, so
#   nginx never reuses one the replica is closing.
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
  # nginx refuses bodies the replicas would refuse, before sending them (the same limit).
  local body_mb=256 a prev=""
  for a in "${CLUSTER_ARGS[@]}"; do
    [ "$prev" = --max-body-mb ] && body_mb=$a
    case $a in --max-body-mb=*) body_mb=${a#--max-body-mb=} ;; esac
    prev=$a
  done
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
    # Uploads: as large as the replicas take (their --max-body-mb), refused here beyond.
    client_max_body_size ${body_mb}m;

    # The volume a request is about, as the replica reads it: the id in
    # /api/volumes/{id}[/data] (only id characters: the value becomes a header), else
    # ?volume=, else the client's X-Voxcast-Volume; "-" for none. Sent to the replica in
    # X-Voxcast-Volume, replacing the client's; the hash key, or a random one for none.
    map \$uri \$path_volume {
        ~^/api/volumes/(?<pv>[A-Za-z0-9._~-]+)(/|\$) \$pv;
        default "";
    }
    map "\$path_volume|\$arg_volume|\$http_x_voxcast_volume" \$volume_hint {
        ~^(?<pv>[^|]+)\| \$pv;
        ~^\|(?<qv>[^|]+)\| \$qv;
        ~^\|\|(?<hv>.+)\$ \$hv;
        default "-";
    }
    map \$volume_hint \$volume_key {
        "-" \$request_id;
        default \$volume_hint;
    }

    upstream voxcast {
        $hash
$servers        keepalive 16;
        # Below a replica's idle timeout (--header-timeout-ms, 10 s): nginx closes an idle
        # connection before the replica does, never sending a request into one being closed.
        keepalive_timeout 5s;
    }

    server {
        listen 127.0.0.1:$CLUSTER_PORT;
        location / {
            proxy_pass http://voxcast;
            proxy_http_version 1.1;
            proxy_set_header Connection "";
            proxy_set_header Host \$host;
            proxy_set_header X-Voxcast-Volume \$volume_hint;
            proxy_connect_timeout 1s;
            proxy_read_timeout 60s;
            # Not http_503: a replica's 503 is deliberate load shedding (see the top of this file).
            proxy_next_upstream error timeout invalid_header http_502 http_504;
            proxy_next_upstream_tries 3;
            proxy_next_upstream_timeout 15s;
            proxy_request_buffering on;
            proxy_buffering on;
            add_header X-Voxcast-Replica \$upstream_addr always;
        }
        # nginx's own 413 (past client_max_body_size) in the replicas' JSON error form.
        error_page 413 @body_too_large;
        location @body_too_large {
            default_type application/json;
            return 413 '{"error":{"status":413,"code":"too_large","field":"body","message":"the body is larger than the limit of ${body_mb} MiB (--max-body-mb of the replicas)","allowed":"at most ${body_mb} MiB"}}\n';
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
