#!/usr/bin/env bash
# Requests per second of the render service: 256x256 fused renders of the embedded head phantom
# from 8 concurrent clients (wrk, from Debian's `wrk` package), against a release build on
# 127.0.0.1. Every request renders: the service caches RGBO volumes, never PNGs.
#   scripts/bench-server.sh [SECONDS] [QUERY]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-30}
query=${2:-width=256&height=256&pipeline=fused}
port=18099
command -v wrk >/dev/null || { echo "wrk is not installed (apt-get install -y wrk)"; exit 1; }
cargo build --release -q -p voxcast-server
bin=${CARGO_TARGET_DIR:-target}/release/voxcast
"$bin" serve --addr "127.0.0.1:$port" --web-dir /nonexistent 2>/dev/null &
pid=$!
trap 'kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null || true' EXIT
for _ in $(seq 100); do curl -sf "http://127.0.0.1:$port/healthz" >/dev/null && break; sleep 0.1; done
url="http://127.0.0.1:$port/api/render?$query"
curl -sf -o /dev/null "$url"   # warm-up: the first render builds the macrocell ranges
cpu() { awk '{print $14 + $15}' "/proc/$pid/stat"; }   # server user+system time, clock ticks
echo "cores: $(nproc), load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
before=$(cpu)
wrk -t2 -c8 -d"${secs}s" --timeout 30s --latency "$url"
after=$(cpu)
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "server CPU seconds during the run: $(( (after - before) / $(getconf CLK_TCK) )) of $(( secs * $(nproc) )) available"
curl -s "http://127.0.0.1:$port/metrics" | grep -E '^voxcast_render_seconds_(sum|count)|^voxcast_renders_rejected_total|^voxcast_samples_total'
