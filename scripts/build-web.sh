#!/usr/bin/env bash
# Builds the browser viewer into web/dist (scripts/run.sh calls this before starting the server).
# Installs the wasm32 build's pinned nightly and the pinned wasm-bindgen-cli first when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
VOXCAST_SKIP_BROWSER=1 ./scripts/setup.sh >/dev/null
exec ./web/build.sh
