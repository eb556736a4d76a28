#!/usr/bin/env bash
# The cluster test (issue 17), run by scripts/test.sh: 3 replicas sharing one volume store behind
# nginx (scripts/cluster-lib.sh). Uploads through nginx and renders every upload from every
# replica; checks the viewer's page, listing and POST render through nginx; then a steady load of
# Levoy renders in three phases: consistent hashing, round-robin, and consistent hashing while one
# replica is killed (SIGKILL) and restarted. Prints requests sent / succeeded / failed, p50 and p99
# during the kill, and the RGBO cache hit rate of each phase; fails on any failed GET.
# Writes the figures to target/cluster-test.md. About a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v nginx >/dev/null || { echo "nginx is missing: run scripts/setup.sh" >&2; exit 1; }
# VOXCAST_TEST_PROFILE=test (what scripts/test.sh sets) reuses the native tests' build (opt-level
# 2) instead of a release build of every dependency; the default is release.
profile=${VOXCAST_TEST_PROFILE:-release}
case "$profile" in release) out=target/release ;; test|dev) out=target/debug ;; *) out=target/$profile ;; esac
# With the test profile, the whole workspace's features (as `cargo test --workspace` built them):
# the binaries are then already built; `-p voxcast-server` alone would rebuild what its features
# change.
if [ "$profile" = release ]; then packages=(-p voxcast-server); else packages=(--workspace); fi
cargo build --profile "$profile" --quiet "${packages[@]}" --bin voxcast --example cluster_load
LOAD=$out/examples/cluster_load
export CLUSTER_BIN=$out/voxcast
n=3
SECONDS_PER_PHASE=${CLUSTER_TEST_SECONDS:-8}
RATE=${CLUSTER_TEST_RATE:-16}
RGBO_MB=1
NVOL=24
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
CLUSTER_RUN=$(mktemp -d -t voxcast-cluster-test.XXXXXX)
CLUSTER_STORE=$CLUSTER_RUN/store
CLUSTER_PORT=$(free_port)
# Replica ports: a free block (replica i on CLUSTER_BASE + i).
for _ in $(seq 20); do
  CLUSTER_BASE=$((20000 + RANDOM % 30000))
  python3 - "$CLUSTER_BASE" "$n" <<'EOF' && break
import socket, sys
b, n = int(sys.argv[1]), int(sys.argv[2])
for p in range(b + 1, b + n + 1):
    s = socket.socket(); s.bind(("127.0.0.1", p)); s.close()
EOF
done
CLUSTER_ARGS=(--web-dir web/dist --rgbo-cache-mb "$RGBO_MB" --max-volume-mb 256 --render-timeout-ms 20000)
source scripts/cluster-lib.sh
trap 'stop_cluster "$n"' EXIT
fail() { echo "cluster test FAILED: $*" >&2; echo "logs: $CLUSTER_RUN" >&2; exit 1; }

for i in $(seq "$n"); do start_replica "$i"; done
for i in $(seq "$n"); do wait_healthy "$(replica_port "$i")"; done
write_nginx_conf "$n" consistent
start_nginx
front="http://127.0.0.1:$CLUSTER_PORT"
echo "cluster: $front, replicas on $(replica_port 1)..$(replica_port "$n"), store $CLUSTER_STORE"

# NVOL 32^3 u8 volumes (a ball of a different radius and value each), uploaded through nginx.
# Each one's u8 RGBO volume is 128 KiB, so a replica's 1 MiB RGBO cache holds 8 of the 24: about
# its share under consistent hashing, a third of what each replica sees under round-robin.
vols=()
for v in $(seq "$NVOL"); do
  python3 - "$v" >"$CLUSTER_RUN/vol$v.raw" <<'EOF'
import sys
v = int(sys.argv[1]); n = 32; r2 = (5 + 0.4 * v) ** 2; c = (n - 1) / 2
row = bytearray(n)
out = bytearray()
for z in range(n):
    for y in range(n):
        for x in range(n):
            d = (x - c) ** 2 + (y - c) ** 2 + (z - c) ** 2
            row[x] = min(255, 60 + 8 * v) if d < r2 else (30 if d < r2 * 1.3 else 0)
        out += row
sys.stdout.buffer.write(out)
EOF
  code=$(curl -sS -o "$CLUSTER_RUN/up$v.json" -w '%{http_code}' --data-binary "@$CLUSTER_RUN/vol$v.raw" \
    "$front/api/volumes?name=ball$v&dims=32,32,32&type=uint8&spacing=1,1,1")
  [ "$code" = 201 ] || fail "upload $v through nginx: $code $(cat "$CLUSTER_RUN/up$v.json")"
  vols+=("$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["id"])' "$CLUSTER_RUN/up$v.json")")
done
echo "uploaded through nginx: ${vols[*]}"

# Every replica renders every upload (from the shared store), with one ETag per volume.
for id in "${vols[@]}"; do
  tags=""
  for i in $(seq "$n"); do
    tag=$(curl -fsS -o /dev/null -D - "http://127.0.0.1:$(replica_port "$i")/api/render?volume=$id&width=64&height=64" \
      | tr -d '\r' | sed -n 's/^etag: //Ip') || fail "replica $i cannot render $id"
    tags+="$tag "
  done
  [ "$(echo "$tags" | tr ' ' '\n' | sort -u | grep -c .)" = 1 ] || fail "$id: ETags differ between replicas: $tags"
done
echo "every replica renders every upload, same ETag: yes"

# The viewer and the API through nginx: the page, the listing (whichever replica answers), the
# viewer's POST render with its X-Voxcast-Volume header (routed like the GETs of that volume).
if [ -f web/dist/index.html ]; then
  curl -fsS -o /dev/null "$front/" || fail "the viewer's page through nginx"
  curl -fsS -o /dev/null "$front/api.js" || fail "the viewer's modules through nginx"
fi
for _ in 1 2 3; do
  count=$(curl -fsS "$front/api/volumes" | python3 -c 'import json,sys; print(len(json.load(sys.stdin)["volumes"]))')
  [ "$count" = $((NVOL + 1)) ] || fail "the listing through nginx has $count volumes, not $((NVOL + 1))"
done
id=${vols[0]}
r_get=$(curl -fsS -o /dev/null -D - "$front/api/render?volume=$id&width=32&height=32" | tr -d '\r' | sed -n 's/^x-voxcast-replica: //Ip')
r_post=$(curl -fsS -o /dev/null -D - -H 'content-type: application/json' -H "x-voxcast-volume: $id" \
  --data "{\"volume\":\"$id\",\"width\":32,\"height\":32}" "$front/api/render" | tr -d '\r' | sed -n 's/^x-voxcast-replica: //Ip')
[ -n "$r_get" ] && [ "$r_get" = "$r_post" ] || fail "POST with X-Voxcast-Volume went to $r_post, GETs of $id to $r_get"
curl -fsS -o /dev/null "$front/api/volumes/$id/data" || fail "volume download through nginx"
echo "viewer page, listing, POST render (header-routed to $r_post) and download through nginx: yes"

# Sums a counter over the replicas; replica I's value alone with `only I`.
scrape() {
  local name=$1 i sum=0 v
  for i in $(seq "$n"); do
    [ "${2:-}" = only ] && [ "$i" != "$3" ] && continue
    v=$(curl -fsS "http://127.0.0.1:$(replica_port "$i")/metrics" 2>/dev/null | awk -v m="$name" '$1 == m { print $2 }')
    sum=$((sum + ${v:-0}))
  done
  echo "$sum"
}
paths_for() {
  local step=$1 p=() id z
  for id in "${vols[@]}"; do
    for z in 1.0 1.3; do p+=("/api/render?volume=$id&pipeline=levoy&width=96&height=96&zoom=$z&step=$step"); done
  done
  printf '%s\n' "${p[@]}" | shuf --random-source=<(yes)
}
hit_rate() { python3 -c "import sys; h,m=int(sys.argv[1]),int(sys.argv[2]); print(f'{100*h/max(1,h+m):.1f} % ({h} hits, {m} misses)')" "$1" "$2"; }

phase() { # NAME STEP: a steady load through nginx; sets hits, misses and the summary line.
  local name=$1 step=$2
  local h0 m0
  h0=$(scrape voxcast_rgbo_cache_hits_total); m0=$(scrape voxcast_rgbo_cache_misses_total)
  mapfile -t paths < <(paths_for "$step")
  "$LOAD" run "127.0.0.1:$CLUSTER_PORT" "$SECONDS_PER_PHASE" "$RATE" "$CLUSTER_RUN/$name.txt" "${paths[@]}"
  hits=$(( $(scrape voxcast_rgbo_cache_hits_total) - h0 )); misses=$(( $(scrape voxcast_rgbo_cache_misses_total) - m0 ))
}

phase consistent 0.5
hr_consistent=$(hit_rate "$hits" "$misses"); s_consistent=$("$LOAD" summary "$CLUSTER_RUN/consistent.txt")
write_nginx_conf "$n" round-robin; reload_nginx
phase round-robin 0.6
hr_rr=$(hit_rate "$hits" "$misses"); s_rr=$("$LOAD" summary "$CLUSTER_RUN/round-robin.txt")
write_nginx_conf "$n" consistent; reload_nginx

# The kill: replica 2 is killed 2 s into the load and restarted 2.5 s later.
h0=$(scrape voxcast_rgbo_cache_hits_total); m0=$(scrape voxcast_rgbo_cache_misses_total)
mapfile -t paths < <(paths_for 0.7)
"$LOAD" run "127.0.0.1:$CLUSTER_PORT" "$((SECONDS_PER_PHASE + 4))" "$RATE" "$CLUSTER_RUN/kill.txt" "${paths[@]}" &
load_pid=$!
sleep 2
lost_h=$(scrape voxcast_rgbo_cache_hits_total only 2); lost_m=$(scrape voxcast_rgbo_cache_misses_total only 2)
kill_replica 2
# Replica 2 is dead from here (kill_replica waits for the process) until start_replica: no
# request can be answered by it in between. Taking the time before the kill, or the end at
# "healthy" (after the new process may already have answered), let the check race the replica.
kill_ms=$(date +%s%3N)
sleep 2.5
restart_ms=$(date +%s%3N)
start_replica 2
wait_healthy "$(replica_port 2)"
back_ms=$(date +%s%3N)
wait "$load_pid"
hits=$(( $(scrape voxcast_rgbo_cache_hits_total) + lost_h - h0 )); misses=$(( $(scrape voxcast_rgbo_cache_misses_total) + lost_m - m0 ))
hr_kill=$(hit_rate "$hits" "$misses")
s_kill=$("$LOAD" summary "$CLUSTER_RUN/kill.txt")
s_window=$("$LOAD" summary "$CLUSTER_RUN/kill.txt" "$kill_ms" "$back_ms")
served_by_2=$(awk -v a="$kill_ms" -v b="$restart_ms" -v r="127.0.0.1:$(replica_port 2)" '$1 >= a && $1 < b && $4 == r' "$CLUSTER_RUN/kill.txt" | wc -l)
after_back=$(awk -v b="$back_ms" -v r="127.0.0.1:$(replica_port 2)" '$1 >= b && $4 == r' "$CLUSTER_RUN/kill.txt" | wc -l)
# nginx lists every replica it tried in X-Voxcast-Replica: a comma means a retry on the next one.
retried=$(awk '$4 ~ /,/' "$CLUSTER_RUN/kill.txt" | wc -l)

row() { read -r sent ok failed p50 p99 <<<"$2"; printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$1" "$sent" "$ok" "$failed" "$p50" "$p99" "$3"; }
{
  echo "Cluster test ($(date -u '+%Y-%m-%d %H:%M UTC'), commit $(git rev-parse --short HEAD)$(git diff --quiet || echo ' with uncommitted changes'), load average $(cut -d' ' -f1-3 /proc/loadavg)):"
  echo "$n replicas, nginx $(nginx -v 2>&1 | sed 's/.*nginx\///'), $RATE Levoy renders/s (96², $NVOL volumes of 32³ x 2 zooms, open loop) for $SECONDS_PER_PHASE s a phase, --rgbo-cache-mb $RGBO_MB a replica."
  echo
  echo "| phase | sent | succeeded | failed | p50 ms | p99 ms | RGBO cache hit rate |"
  echo "|---|---|---|---|---|---|---|"
  row "consistent hashing" "$s_consistent" "$hr_consistent"
  row "round-robin" "$s_rr" "$hr_rr"
  row "consistent, replica 2 killed and restarted" "$s_kill" "$hr_kill"
  row "... during the kill ($(( back_ms - kill_ms )) ms until healthy again)" "$s_window" "-"
  echo
  echo "Kill phase: $((SECONDS_PER_PHASE + 4)) s; requests answered by replica 2 while it was down (killed to restarted): $served_by_2, after it was healthy again: $after_back; requests nginx retried on another replica: $retried."
} | tee target/cluster-test.md
read -r _ _ failed _ _ <<<"$s_kill"
read -r _ _ failed_c _ _ <<<"$s_consistent"
read -r _ _ failed_r _ _ <<<"$s_rr"
[ "$failed" = 0 ] && [ "$failed_c" = 0 ] && [ "$failed_r" = 0 ] || fail "failed GETs: $failed_c, $failed_r, $failed (kill)"
[ "$served_by_2" = 0 ] || fail "replica 2 answered $served_by_2 requests while it was down"
echo "cluster test passed"
