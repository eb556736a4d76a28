#!/usr/bin/env bash
# The main job: the HTTP render service on the embedded head phantom, http://127.0.0.1:8080/.
# Arguments go to `voxcast serve`, e.g. `--addr 0.0.0.0:8080 --volume ../shared/data/ct-head/CThead.nhdr
# --orientation CThead=LPI` (the CT head file states no orientation; its slices run from the crown down).
# The browser viewer is served from web/dist when it has been built (scripts/build-web.sh, when
# present, builds it first); otherwise `/` is a page of server-rendered previews.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -x scripts/build-web.sh ]; then ./scripts/build-web.sh; fi
exec cargo run --release -q -p voxcast-server -- serve "$@"
