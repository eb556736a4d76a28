#!/usr/bin/env bash
# wasm against native, one thread, on the browser benchmark's scene (head phantom, 512x512,
# step 0.5): builds the viewer crate for wasm32 as the viewer ships it (shared memory), with and
# without SIMD (simd128), for Node, runs
# web/bench-node.cjs on both, then the native example it is compared with. Honours
# CARGO_TARGET_DIR; needs node, the pinned nightly and wasm-bindgen-cli (scripts/setup.sh installs them).
# With `ceiling` as the second argument, the perf suite's ceiling variants on that scene instead
# (per ray, per transparent and per shaded sample), in wasm with simd128 and natively.
#   scripts/wasm-bench.sh [repeats] [ceiling]
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir=${CARGO_TARGET_DIR:-target}
repeats=${1:-5}
mode=${2:-}
out="$target_dir/wasm-bench"
for variant in plain simd; do
  # The viewer's build (scripts/wasm-tests.sh: shared memory, the pinned nightly), with simd128
  # or without.
  simd=0
  if [ "$variant" = simd ]; then simd=1; fi
  (
    VOXCAST_WASM_SIMD=$simd
    # shellcheck source=wasm-tests.sh
    . scripts/wasm-tests.sh
    env "${wasm_env[@]}" cargo build -p voxcast-web --target wasm32-unknown-unknown --release --quiet
    wasm-bindgen --target nodejs --out-dir "$out/$variant" "$wasm_target_dir/wasm32-unknown-unknown/release/voxcast_web.wasm"
  )
done
for variant in plain simd; do
  if [ "$mode" = ceiling ] && [ "$variant" = plain ]; then continue; fi
  node web/bench-node.cjs "$(cd "$out/$variant" && pwd)/voxcast_web.js" "$repeats" "$variant" $mode
done
cargo run --release --quiet -p voxcast-web --example native_bench -- "$repeats" $mode
