#!/usr/bin/env bash
# The browser's total memory when the viewer opens a large CT (512x512x300 int16, generated from
# ../shared/data's CT head), at 1, 2, 4 and 8 render workers, against NiiVue opening the same file
# in the same headless Chromium (benches/browser/memory.mjs; /usr/bin/chromium, node 20). Installs
# benches/browser's pinned packages (playwright-core, @niivue/niivue) on first use. Builds
# nothing: point it at a server binary and a built viewer.
#   VOXCAST_SERVER_BIN=path   the server binary (default target/debug/voxcast)
#   VOXCAST_WEB_DIR=path      the built viewer (default web/dist, from web/build.sh)
#   scripts/browser-memory.sh [--workers 1,2,4,8] [--rounds 3] [--out FILE.md] [--json FILE] [--screenshots DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
[ -d benches/browser/node_modules ] || (cd benches/browser && npm ci --no-audit --no-fund)
exec node benches/browser/memory.mjs "$@"
