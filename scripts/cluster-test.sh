#!/usr/bin/env bash
# The cluster test (issue 17), run by scripts/test.sh: 3 replicas sharing one volume store behind
# nginx (scripts/cluster-lib.sh). Uploads through nginx and renders every upload from every
# replica; checks the viewer's page, listing and POST render through nginx; then a steady load of
# Levoy renders in three phases: consistent hashing, round-robin, and consistent hashing while one
# replica is killed (SIGKILL) and restarted. Prints requests sent / succeeded / failed, p50 and p99
# during the kill, and the RGBO cache hit rate of each phase; fails on any failed GET.
# Trust under faults and attack (issue 27): routing hints cannot make a replica load another
# volume; one bad 1 MiB upload every 0.25 s costs the other clients at most 1 % of their
# requests; a burst past the render queue costs no more errors through the cluster than on one
# server (and no 502); a restarted replica gets its share back within 5 s of being healthy.
# Writes the figures to target/cluster-test.md. About a minute and a half.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v nginx >/dev/null || { echo "nginx is missing: run scripts/setup.sh" >&2; exit 1; }
# VOXCAST_TEST_PROFILE=test (what scripts/test.sh sets) reuses the native tests' build (the core
# at opt-level 2, the rest at 1) instead of a release build of every dependency; the default is
# release.
profile=${VOXCAST_TEST_PROFILE:-release}
target=${CARGO_TARGET_DIR:-target}
case "$profile" in release) out=$target/release ;; test|dev) out=$target/debug ;; *) out=$target/$profile ;; esac
# With the test profile, the whole workspace's features (as `cargo test --workspace` built them):
# the binaries are then already built; `-p voxcast-server` alone would rebuild what its features
# change.
if [ "$profile" = release ]; then packages=(-p voxcast-server); else packages=(--workspace); fi
cargo build --profile "$profile" --quiet "${packages[@]}" --bin voxcast --example cluster_load
n=3
SECONDS_PER_PHASE=${CLUSTER_TEST_SECONDS:-8}
RATE=${CLUSTER_TEST_RATE:-16}
RGBO_MB=1
NVOL=24
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
CLUSTER_RUN=$(mktemp -d -t voxcast-cluster-test.XXXXXX)
CLUSTER_STORE=$CLUSTER_RUN/store
# Copies of what was just built: a build in the same target folder while the test runs (the
# replica restart re-executes the binary) cannot swap them.
cp "$out/voxcast" "$out/examples/cluster_load" "$CLUSTER_RUN/"
LOAD=$CLUSTER_RUN/cluster_load
export CLUSTER_BIN=$CLUSTER_RUN/voxcast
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
# The render slots and queue of a 2-core machine, whatever this one has: the overload phase's
# burst must exceed one server's queue everywhere. Bodies up to 1 MiB (nginx refuses more).
CLUSTER_ARGS=(--web-dir web/dist --rgbo-cache-mb "$RGBO_MB" --max-volume-mb 256 --render-timeout-ms 20000
  --max-renders 8 --max-queue 16 --max-body-mb 1)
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

# Routing hints (issue 27): nginx replaces a client's X-Voxcast-Volume with the volume it routed
# on, and a replica refuses a request naming another volume before loading it. The probe volume
# is uploaded to replica 1 directly, so no other replica holds it in memory yet.
header_of() { tr -d '\r' | sed -n "s/^$1: //Ip"; }
gauge() { curl -fsS "http://127.0.0.1:$1/metrics" | awk -v m="$2" '$1 == m { print $2 }'; }
python3 -c 'import sys; sys.stdout.buffer.write(bytes(range(256)) * 128)' >"$CLUSTER_RUN/probe.raw"
probe=$(curl -fsS --data-binary "@$CLUSTER_RUN/probe.raw" "http://127.0.0.1:$(replica_port 1)/api/volumes?name=probe&dims=32,32,32&type=uint8" \
  | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])') || fail "the probe upload to replica 1"
other="" other_port=""
for id in "${vols[@]}"; do # a volume whose replica is not replica 1
  r=$(curl -fsS -o /dev/null -D - "$front/api/volumes/$id" | header_of x-voxcast-replica)
  if [ "$r" != "127.0.0.1:$(replica_port 1)" ]; then other=$id other_port=${r##*:}; break; fi
done
[ -n "$other" ] || fail "every volume went to replica 1"
before=$(gauge "$other_port" voxcast_volumes)
misrouted() { # ARGS...: curl arguments; the answer must be 400 misrouted.
  local out
  out=$(curl -sS -w ' %{http_code}' "$@")
  case $out in *'"misrouted"'*' 400') ;; *) fail "expected 400 misrouted for $*: $out" ;; esac
}
body="{\"volume\":\"$probe\",\"width\":32,\"height\":32}"
misrouted -H 'content-type: application/json' -H "x-voxcast-volume: $other" --data "$body" "$front/api/render"
misrouted -H 'content-type: application/json' -H "x-voxcast-volume: $other" --data "$body" \
  "http://127.0.0.1:$other_port/api/render"
misrouted -H "x-voxcast-volume: $other" "http://127.0.0.1:$other_port/api/render?volume=$probe&width=32&height=32"
misrouted -H "x-voxcast-volume: $other" "http://127.0.0.1:$other_port/api/volumes/$probe/data"
# ?volume= percent-encoded: nginx hashes it as sent, the replica decodes it: refused, not loaded.
misrouted "$front/api/render?volume=%$(printf '%02x' "'${probe:0:1}")${probe:1}&width=32&height=32"
after=$(gauge "$other_port" voxcast_volumes)
[ "$before" = "$after" ] || fail "refused requests loaded the probe on port $other_port: $before -> $after volumes"
# A POST without a hint is routed on no volume and served where it lands, as a plain request
# without a routing key is (after the gauge check: it may land on that replica and load the probe).
code=$(curl -sS -o /dev/null -w '%{http_code}' -H 'content-type: application/json' --data "$body" "$front/api/render")
[ "$code" = 200 ] || fail "POST /api/render without X-Voxcast-Volume through nginx: $code"
# A client's header cannot override the query nginx routes on: the replica sees nginx's hint.
code=$(curl -sS -o /dev/null -w '%{http_code}' -H "x-voxcast-volume: $other" "$front/api/render?volume=$probe&width=32&height=32")
[ "$code" = 200 ] || fail "GET ?volume=$probe with a client's X-Voxcast-Volume: $other through nginx: $code"
# The gauge sees a load (so the check above can fail): a plain request on that replica loads it.
code=$(curl -sS -o /dev/null -w '%{http_code}' "http://127.0.0.1:$other_port/api/render?volume=$probe&width=32&height=32")
[ "$code" = 200 ] && [ "$(gauge "$other_port" voxcast_volumes)" = $((after + 1)) ] \
  || fail "a plain render of the probe on port $other_port: $code, volumes $(gauge "$other_port" voxcast_volumes)"
echo "routing hints: 5 misrouted requests refused (400), the probe not loaded by them; nginx overrides client hints: yes"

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
  [ "$count" = $((NVOL + 2)) ] || fail "the listing through nginx has $count volumes, not $((NVOL + 2))"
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

# Mixed GETs of other clients: Levoy renders, slices and downloads of every volume.
mixed_paths() {
  local p=() id
  for id in "${vols[@]}"; do
    p+=("/api/render?volume=$id&pipeline=levoy&width=96&height=96&step=$1" "/api/slice?volume=$id&axis=k&index=16"
      "/api/volumes/$id/data")
  done
  printf '%s\n' "${p[@]}" | shuf --random-source=<(yes)
}
status_count() { awk -v s="$2" '$3 == s' "$1" | wc -l; }
disabled() { grep -c 'temporarily disabled' "$CLUSTER_RUN/nginx-error.log" || true; }

# Bad uploads (issue 27): one every 0.25 s, refused by a replica before it reads the 1 MiB body
# (a control character in the name: 400; a layout past the upload limit: 413; an unknown
# parameter: 400), and one in four past nginx's own 1 MiB limit (its JSON 413), during a steady
# load of the others' GETs. None may cost the others more than 1 % of their requests, reach
# its client as anything but its refusal, or take a replica out of nginx's ring.
head -c 1048576 /dev/zero >"$CLUSTER_RUN/bad.raw"
head -c 1048577 /dev/zero >"$CLUSTER_RUN/too-big.raw"
BAD=$((SECONDS_PER_PHASE * 4))
bad_uploads() {
  local k q f
  for k in $(seq "$BAD"); do
    f=$CLUSTER_RUN/bad.raw
    case $((k % 4)) in
      0) q="name=bad%01name.raw&dims=1024,1024,1&type=uint8" ;;
      1) q="name=big.raw&dims=100000,100000,100&type=uint16" ;;
      2) q="name=x.raw&dims=1024,1024,1&type=uint8&colour=red" ;;
      3) q="name=x.raw&dims=1024,1024,1&type=uint8"; f=$CLUSTER_RUN/too-big.raw ;;
    esac
    curl -sS -o /dev/null -w "%{http_code} $((k % 4))\n" --data-binary "@$f" "$front/api/volumes?$q" \
      >>"$CLUSTER_RUN/bad-uploads.txt" 2>/dev/null &
    sleep 0.25
  done
  wait
}
: >"$CLUSTER_RUN/bad-uploads.txt"
disabled0=$(disabled)
mapfile -t paths < <(mixed_paths 0.8)
bad_uploads &
bad_pid=$!
"$LOAD" run "127.0.0.1:$CLUSTER_PORT" "$SECONDS_PER_PHASE" "$RATE" "$CLUSTER_RUN/bad-uploads-load.txt" "${paths[@]}"
wait "$bad_pid"
s_bad=$("$LOAD" summary "$CLUSTER_RUN/bad-uploads-load.txt")
read -r bad_sent _ bad_failed _ _ <<<"$s_bad"
bad_disabled=$(( $(disabled) - disabled0 ))
bad_answers=$(sort "$CLUSTER_RUN/bad-uploads.txt" | uniq -c | awk '{ printf "%s%s x %s (kind %s)", sep, $1, $2, $3; sep = ", " }')
bad_right=$(awk '($2 == 0 || $2 == 2) && $1 == 400 || ($2 == 1 || $2 == 3) && $1 == 413' "$CLUSTER_RUN/bad-uploads.txt" | wc -l)
echo "bad uploads: $BAD sent, answers $bad_answers; the others' GETs: $s_bad; replicas nginx disabled: $bad_disabled"

# Overload (issue 27): the same burst past the render queue (8 slots and 16 waiting a server),
# 120 requests in 0.12 s (fused renders of the phantom, slices and downloads), first to one
# server (replica 1 directly), then through nginx. Either may shed requests, but only as 503
# (with Retry-After, passed through), and the cluster never answers 502 nor disables a replica.
# How many each sheds is not compared: which lane a render takes (the cheap lane, shared with
# slices, or the render slots) follows each replica's measured render speed, so the counts move
# with the machine's load from run to run.
overload_paths() {
  local k id
  for k in $(seq 0 23); do
    id=${vols[$k]}
    printf '%s\n' "/api/render?width=128&height=128&azimuth=$((k * 15))" "/api/slice?volume=$id&axis=i&index=$((k + 4))" \
      "/api/render?width=128&height=128&azimuth=$((k * 15 + 7))" "/api/volumes/$id/data" \
      "/api/render?width=128&height=128&elevation=$k"
  done
}
mapfile -t paths < <(overload_paths)
"$LOAD" run "127.0.0.1:$(replica_port 1)" 0.12 1000 "$CLUSTER_RUN/overload-one.txt" "${paths[@]}"
disabled0=$(disabled)
"$LOAD" run "127.0.0.1:$CLUSTER_PORT" 0.12 1000 "$CLUSTER_RUN/overload-cluster.txt" "${paths[@]}"
over_disabled=$(( $(disabled) - disabled0 ))
s_one=$("$LOAD" summary "$CLUSTER_RUN/overload-one.txt"); s_cl=$("$LOAD" summary "$CLUSTER_RUN/overload-cluster.txt")
read -r _ _ one_failed _ _ <<<"$s_one"; read -r _ _ cl_failed _ _ <<<"$s_cl"
# Failed requests that are not renders (slices, downloads), and failures that are not a shed 503.
other_failed() { awk '$3 !~ /^2/ && $5 !~ /^\/api\/render/' "$1" | wc -l; }
not_shed() { awk '$3 !~ /^2/ && $3 != 503' "$1" | wc -l; }
one_other=$(other_failed "$CLUSTER_RUN/overload-one.txt"); cl_other=$(other_failed "$CLUSTER_RUN/overload-cluster.txt")
cl_502=$(status_count "$CLUSTER_RUN/overload-cluster.txt" 502)
echo "overload: one server $s_one ($one_other not renders); cluster $s_cl ($cl_other not renders, $cl_502 x 502); replicas nginx disabled: $over_disabled"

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
# Recovery: how soon after it is healthy nginx sends replica 2 its share again, polled with a
# volume replica 2 answered for in the consistent phase (at most 10 s).
home2=$(awk -v r="127.0.0.1:$(replica_port 2)" '$4 == r { print $5; exit }' "$CLUSTER_RUN/consistent.txt")
home2=${home2#*volume=}; home2=${home2%%&*}
recovered_ms=""
for _ in $(seq 100); do
  r=$(curl -sS -o /dev/null -D - "$front/api/volumes/$home2" | header_of x-voxcast-replica)
  if [ "$r" = "127.0.0.1:$(replica_port 2)" ]; then recovered_ms=$(date +%s%3N); break; fi
  sleep 0.1
done
wait "$load_pid"
hits=$(( $(scrape voxcast_rgbo_cache_hits_total) + lost_h - h0 )); misses=$(( $(scrape voxcast_rgbo_cache_misses_total) + lost_m - m0 ))
hr_kill=$(hit_rate "$hits" "$misses")
s_kill=$("$LOAD" summary "$CLUSTER_RUN/kill.txt")
s_window=$("$LOAD" summary "$CLUSTER_RUN/kill.txt" "$kill_ms" "$back_ms")
served_by_2=$(awk -v a="$kill_ms" -v b="$restart_ms" -v r="127.0.0.1:$(replica_port 2)" '$1 >= a && $1 < b && $4 == r' "$CLUSTER_RUN/kill.txt" | wc -l)
after_back=$(awk -v b="$back_ms" -v r="127.0.0.1:$(replica_port 2)" '$1 >= b && $4 == r' "$CLUSTER_RUN/kill.txt" | wc -l)
# nginx lists every replica it tried in X-Voxcast-Replica: a comma means a retry on the next one.
retried=$(awk '$4 ~ /,/' "$CLUSTER_RUN/kill.txt" | wc -l)

if [ -n "$recovered_ms" ]; then recovery="$((recovered_ms - back_ms)) ms"; else recovery="not within 10 s"; fi
mkdir -p target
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
  row "one bad 1 MiB upload every 0.25 s ($BAD), consistent, mixed GETs" "$s_bad" "-"
  row "overload burst, one server (120 in 0.12 s)" "$s_one" "-"
  row "overload burst, the cluster (the same 120)" "$s_cl" "-"
  echo
  echo "Kill phase: $((SECONDS_PER_PHASE + 4)) s; requests answered by replica 2 while it was down (killed to restarted): $served_by_2, after it was healthy again: $after_back; requests nginx retried on another replica: $retried; restart to healthy $(( back_ms - restart_ms )) ms, healthy to routed to again: $recovery."
  echo "Bad uploads: answers $bad_answers (kinds: 0 a control character in the name, 1 a layout past the upload limit, 2 an unknown parameter, 3 past nginx's 1 MiB); replicas nginx disabled: $bad_disabled."
  echo "Overload: failed requests that are not renders: one server $one_other, the cluster $cl_other; 502s of the cluster: $cl_502; replicas nginx disabled: $over_disabled."
} | tee target/cluster-test.md
read -r _ _ failed _ _ <<<"$s_kill"
read -r _ _ failed_c _ _ <<<"$s_consistent"
read -r _ _ failed_r _ _ <<<"$s_rr"
[ "$failed" = 0 ] && [ "$failed_c" = 0 ] && [ "$failed_r" = 0 ] || fail "failed GETs: $failed_c, $failed_r, $failed (kill)"
[ "$served_by_2" = 0 ] || fail "replica 2 answered $served_by_2 requests while it was down"
[ -n "$recovered_ms" ] && [ $((recovered_ms - back_ms)) -le 5000 ] \
  || fail "nginx did not route to replica 2 within 5 s of it being healthy (${recovered_ms:-never} - $back_ms)"
[ "$bad_right" = "$BAD" ] || fail "bad uploads: $bad_right of $BAD got their refusal, answers: $bad_answers"
[ $((bad_failed * 100)) -le "$bad_sent" ] || fail "bad uploads cost the others $bad_failed of $bad_sent requests (more than 1 %)"
[ "$bad_disabled" = 0 ] || fail "bad uploads took replicas out of nginx's ring $bad_disabled times"
[ "$one_failed" -gt 0 ] || fail "the overload burst did not overload one server: $s_one"
for burst in one cluster; do
  n=$(not_shed "$CLUSTER_RUN/overload-$burst.txt")
  [ "$n" = 0 ] || fail "overload ($burst): $n requests failed with another status than 503 (shed)"
done
[ "$cl_502" = 0 ] && [ "$over_disabled" = 0 ] || fail "overload: $cl_502 answers 502, replicas disabled $over_disabled times"
echo "cluster test passed"
