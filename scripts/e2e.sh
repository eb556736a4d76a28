#!/usr/bin/env bash
# The browser viewer's end-to-end test (tests/e2e): the real page in headless Chromium against
# the real server on 127.0.0.1. Builds web/dist (web/build.sh) and the server first. Called by
# scripts/test.sh, which runs the web crate's wasm tests before it.
#   VOXCAST_SERVER_BIN=path   use this server binary instead of building one
#   VOXCAST_UPDATE_DOCS=1     also refresh docs/viewer.png (the README's screenshot)
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir=${CARGO_TARGET_DIR:-target}

step() { printf '\n== %s\n' "$*"; }

# With VOXCAST_TEST_PROFILE=test (what scripts/test.sh sets) the viewer is the test build's
# cdylib, as the server is the native tests' build: a release build would compile the core for
# wasm32 again and test nothing more.
step "build the viewer (web/dist)"
VOXCAST_WEB_PROFILE=${VOXCAST_TEST_PROFILE:-release} ./web/build.sh

if [ -z "${VOXCAST_SERVER_BIN:-}" ]; then
  step "build the server"
  cargo build --release -p voxcast-server --bin voxcast
  export VOXCAST_SERVER_BIN="$target_dir/release/voxcast"
fi
case "$VOXCAST_SERVER_BIN" in /*) ;; *) VOXCAST_SERVER_BIN="$PWD/$VOXCAST_SERVER_BIN" ;; esac

step "viewer end-to-end test (headless Chromium, server on 127.0.0.1)"
[ -d tests/e2e/node_modules ] || (cd tests/e2e && npm install --no-audit --no-fund --loglevel=error)
(cd tests/e2e && node --test --test-concurrency=1 --test-reporter=spec ./*.test.mjs)
