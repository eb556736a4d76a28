#!/usr/bin/env bash
# Builds the browser viewer into web/dist/: the wasm crate through wasm-bindgen (--target web)
# plus the static files. The server serves web/dist/ (its --web-dir). Nothing here is committed.
#   web/build.sh            release build (what the README's run command uses)
# Honours CARGO_TARGET_DIR. Runs wasm-opt when one is installed (apt package binaryen); the
# viewer does not need it.
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir=${CARGO_TARGET_DIR:-target}
dist=web/dist

cargo build -p voxcast-web --target wasm32-unknown-unknown --release --quiet
rm -rf "$dist"
mkdir -p "$dist/pkg"
wasm-bindgen --target web --out-dir "$dist/pkg" "$target_dir/wasm32-unknown-unknown/release/voxcast_web.wasm"
if command -v wasm-opt >/dev/null; then
  # The bulk-memory and sign-ext features are what rustc emits for wasm32 by default.
  wasm-opt -O3 --enable-bulk-memory --enable-sign-ext --enable-nontrapping-float-to-int \
    --enable-mutable-globals -o "$dist/pkg/voxcast_web_bg.wasm" "$dist/pkg/voxcast_web_bg.wasm"
fi
cp -r web/static/. "$dist/"
echo "web/build.sh: built $dist ($(du -sh "$dist" | cut -f1))"
