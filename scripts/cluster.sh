#!/usr/bin/env bash
# Starts N stateless `voxcast serve` replicas on loopback sharing one volume store, and nginx in
# front (consistent hashing on the volume; see scripts/cluster-lib.sh for the configuration and
# its reasons). Runs until Ctrl-C, then stops everything it started.
#
#   scripts/cluster.sh N [--port 8080] [--store DIR] [--round-robin] [-- extra voxcast serve args]
#
# The store defaults to the server's own default folder (~/.local/share/voxcast/store); replica i
# listens on 127.0.0.1:(18180 + i) (CLUSTER_BASE), where Prometheus scrapes its /metrics.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:?usage: scripts/cluster.sh N [--port P] [--store DIR] [--round-robin] [-- serve args]}
shift
balance=consistent
CLUSTER_STORE=${XDG_DATA_HOME:-$HOME/.local/share}/voxcast/store
CLUSTER_ARGS=()
while [ $# -gt 0 ]; do
  case $1 in
    --port) CLUSTER_PORT=$2; shift 2 ;;
    --store) CLUSTER_STORE=$2; shift 2 ;;
    --round-robin) balance=round-robin; shift ;;
    --) shift; CLUSTER_ARGS=("$@"); break ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
command -v nginx >/dev/null || { echo "nginx is missing: run scripts/setup.sh (apt-get install nginx)" >&2; exit 1; }
[ -x target/release/voxcast ] || cargo build --release -p voxcast-server --bin voxcast
CLUSTER_RUN=$(mktemp -d -t voxcast-cluster.XXXXXX)
mkdir -p "$CLUSTER_STORE"
source scripts/cluster-lib.sh
trap 'stop_cluster "$n"; echo "stopped; logs in $CLUSTER_RUN"' EXIT
for i in $(seq "$n"); do start_replica "$i"; done
for i in $(seq "$n"); do wait_healthy "$(replica_port "$i")"; done
write_nginx_conf "$n" "$balance"
start_nginx
echo "cluster: http://127.0.0.1:$CLUSTER_PORT/ ($n replicas on ports $(replica_port 1)..$(replica_port "$n"), $balance, store $CLUSTER_STORE)"
echo "metrics: $(for i in $(seq "$n"); do printf 'http://127.0.0.1:%s/metrics ' "$(replica_port "$i")"; done)"
echo "logs and nginx.conf: $CLUSTER_RUN (Ctrl-C stops the cluster)"
while sleep 3600; do :; done
