#!/usr/bin/env bash
# Builds the browser viewer into web/dist/: the wasm crate through wasm-bindgen (--target web)
# plus the static files. The server serves web/dist/ (its --web-dir). Nothing here is committed.
#   web/build.sh            release build (what the README's run command uses), with wasm SIMD
#   VOXCAST_WASM_SIMD=0 web/build.sh   without SIMD (simd128), for browsers that lack it
#   VOXCAST_WEB_PROFILE=test web/build.sh   the test profile (the core at opt-level 2), the
#       cdylib of the test suite's one wasm32 test build (scripts/wasm-tests.sh), so that the
#       suite compiles the core for wasm32 once: `cargo build` would resolve the dependencies'
#       features without the tests' dev-dependencies and compile them all again
# The module is built with shared memory (the page and its workers hold one copy of the volume)
# on a pinned nightly, with wasm SIMD (simd128: Chrome 91, Firefox 89, Safari 16.4 and later)
# unless VOXCAST_WASM_SIMD=0: scripts/wasm-tests.sh says how and why. The page must be
# cross-origin isolated for a shared memory (the server sends the headers). Measured on the
# benchmark scene: see docs/decisions.md.
# Honours CARGO_TARGET_DIR. Runs wasm-opt when one is installed (apt package binaryen); the
# viewer does not need it.
set -euo pipefail
cd "$(dirname "$0")/.."
dist=web/dist

simd=${VOXCAST_WASM_SIMD:-1}
# shellcheck source=../scripts/wasm-tests.sh
. scripts/wasm-tests.sh
profile=${VOXCAST_WEB_PROFILE:-release}
case "$profile" in
  release)
    env "${wasm_env[@]}" cargo build -p voxcast-web --target wasm32-unknown-unknown --release --quiet
    wasm="$wasm_target_dir/wasm32-unknown-unknown/release/voxcast_web.wasm"
    ;;
  test)
    # The library's cdylib is an artifact of the suite's one wasm32 test build (the web crate's
    # tests link it): the same packages and features (scripts/wasm-tests.sh) reuse it.
    wasm=$(env "${wasm_env[@]}" cargo test "${wasm_tests[@]}" --test engine --no-run --quiet --message-format=json 2>/dev/null |
      grep -o '"filenames":\["[^"]*/voxcast_web\.wasm"' | sed 's/.*\["//; s/"$//' | tail -1)
    [ -n "$wasm" ] || { echo "web/build.sh: the test build gave no voxcast_web.wasm" >&2; exit 1; }
    ;;
  *) echo "VOXCAST_WEB_PROFILE must be release or test, not $profile" >&2; exit 2 ;;
esac
rm -rf "$dist"
mkdir -p "$dist/pkg"
wasm-bindgen --target web --out-dir "$dist/pkg" "$wasm"
if command -v wasm-opt >/dev/null; then
  # The bulk-memory and sign-ext features are what rustc emits for wasm32 by default.
  features=(--enable-bulk-memory --enable-sign-ext --enable-nontrapping-float-to-int --enable-mutable-globals --enable-threads)
  if [ "$simd" = 1 ]; then features+=(--enable-simd); fi
  wasm-opt -O3 "${features[@]}" -o "$dist/pkg/voxcast_web_bg.wasm" "$dist/pkg/voxcast_web_bg.wasm"
fi
cp -r web/static/. "$dist/"
echo "web/build.sh: built $dist ($(du -sh "$dist" | cut -f1)), $profile profile, wasm SIMD $([ "$simd" = 1 ] && echo on || echo off)"
