#!/usr/bin/env bash
# The main job. Until the HTTP service lands this renders the embedded head phantom with both
# pipelines to PNGs under out/.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p out
for p in levoy fused; do
  VOXCAST_ZOOM=1.6 cargo run --release -q -p voxcast-core --example render -- "$p" phantom "out/phantom-$p.png"
done
