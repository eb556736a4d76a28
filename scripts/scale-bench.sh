#!/usr/bin/env bash
# Volumes bigger than a frame's budget (issue 17): for each size N (default 256 512 1024), writes a
# synthetic N^3 u16 volume into a fresh store (server/examples/scale_volume.rs; 1024^3 is 2 GiB,
# never committed), starts `voxcast serve --store` on it and measures the store load at start-up,
# three fused 512^2 renders, one Levoy render (refused when its RGBO volume would exceed
# --rgbo-cache-mb, default 512), and the server's peak RSS (VmHWM). A benchmark, not a test:
# minutes at 1024^3. Writes target/scale-bench.md.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet -p voxcast-server --bin voxcast --example scale_volume
sizes=${*:-256 512 1024}
out=target/scale-bench.md
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
{
  echo "Scale bench ($(date -u '+%Y-%m-%d %H:%M UTC'), commit $(git rev-parse --short HEAD)$(git diff --quiet || echo ' with uncommitted changes'), $(nproc) cores, load average before $(cut -d' ' -f1-3 /proc/loadavg))."
  echo "Fused renders: 512², default step, reconstruction and preset (head-phantom), azimuth 30; the store file was just written, so it is read from the page cache. Peak RSS is the server's VmHWM after the fused renders, then after the Levoy request (an RGBO volume's zero pages stay untouched, so its RSS can be below its size)."
  echo
  echo "| volume | voxel bytes | generate + store s | load s | fused first ms | fused next ms (2 runs) | peak RSS MiB (fused) | peak - voxels MiB | Levoy | peak RSS MiB after Levoy |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
} >"$out"
for n in $sizes; do
  store=$(mktemp -d -t voxcast-scale.XXXXXX)
  t0=$(date +%s.%N)
  target/release/examples/scale_volume "$n" "$store" >/dev/null
  t1=$(date +%s.%N)
  log="$store/server.log"
  target/release/voxcast serve --addr "127.0.0.1:$port" --web-dir /nonexistent --store "$store" \
    --max-volume-mb 4096 --render-timeout-ms 600000 >"$log" 2>&1 &
  pid=$!
  for _ in $(seq 1200); do curl -fsS -o /dev/null "http://127.0.0.1:$port/healthz" 2>/dev/null && break; sleep 0.1; done
  load=$(sed -n 's/.*volumes loaded in \([0-9.]*\) s/\1/p' "$log")
  url="http://127.0.0.1:$port/api/render?volume=synthetic-$n&width=512&height=512&azimuth=30&pipeline=fused"
  times=()
  for _ in 1 2 3; do
    times+=("$(curl -fsS -o /dev/null -D - "$url" | tr -d '\r' | sed -n 's/^x-render-time-ms: //Ip')")
  done
  hwm_fused=$(awk '/VmHWM/ { print $2 }' "/proc/$pid/status")
  levoy=$(curl -sS -o "$store/levoy.json" -w '%{http_code} %{time_total}' "http://127.0.0.1:$port/api/render?volume=synthetic-$n&width=512&height=512&azimuth=30&pipeline=levoy")
  if [ "${levoy%% *}" = 200 ]; then levoy="200 in ${levoy#* } s"; else levoy="${levoy%% *}: $(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["error"]["message"])' "$store/levoy.json")"; fi
  hwm=$(awk '/VmHWM/ { print $2 }' "/proc/$pid/status")
  kill "$pid"; wait "$pid" 2>/dev/null || true
  bytes=$((n * n * n * 2))
  printf '| %s³ u16 | %s | %.1f | %s | %s | %s, %s | %.0f | %.0f | %s | %.0f |\n' "$n" "$bytes" \
    "$(echo "$t1 - $t0" | bc)" "$load" "${times[0]}" "${times[1]}" "${times[2]}" \
    "$(echo "$hwm_fused / 1024" | bc -l)" "$(echo "$hwm_fused / 1024 - $bytes / 1048576" | bc -l)" "$levoy" \
    "$(echo "$hwm / 1024" | bc -l)" >>"$out"
  rm -rf "$store"
done
echo >>"$out"
echo "Load average after: $(cut -d' ' -f1-3 /proc/loadavg)." >>"$out"
cat "$out"
