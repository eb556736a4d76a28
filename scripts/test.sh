#!/usr/bin/env bash
# The whole test suite: set-up, then native tests, the core's tests on wasm32 in Node and in
# headless Chromium, and the browser end-to-end test when the viewer is present.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
# A cold build gains nothing from incremental compilation's bookkeeping.
if [ -n "${CI:-}" ]; then export CARGO_INCREMENTAL=0; fi

step() { printf '\n== %s\n' "$*"; }

step "format and lints"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings

step "native tests"
# Tests that need ../shared/data list themselves here when it is missing (they fail under CI).
skip_log="$PWD/target/voxcast-skipped-tests.txt"
rm -f "$skip_log"
cargo test --workspace --quiet
if [ -s "$skip_log" ]; then
  echo "== tests skipped for missing data:"
  cat "$skip_log"
fi

step "fuzzing every parser, 6 s a target (nightly, cargo fuzz without ASan; zero crashes)"
FUZZ_SANITIZER=none ./scripts/fuzz.sh 6

export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner
# The runner gives a headless browser run 20 s in all by default (WASM_BINDGEN_TEST_TIMEOUT);
# the core suite takes about 15 s on this machine and more on a slower one, which failed CI.
export WASM_BINDGEN_TEST_TIMEOUT=${WASM_BINDGEN_TEST_TIMEOUT:-600}
step "core tests on wasm32 in Node"
cargo test -p voxcast-core --no-default-features --target wasm32-unknown-unknown

step "formats orientation tests on wasm32 in Node"
cargo test -p voxcast-formats --test orientation --target wasm32-unknown-unknown
step "DICOM reader tests on wasm32 in Node (the viewer parses dropped series there)"
cargo test -p voxcast-formats --test dicom --target wasm32-unknown-unknown

step "core tests on wasm32 with SIMD (simd128) in Node"
# The viewer ships with simd128 (web/build.sh); the tests above are the build without it.
RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+simd128" \
  cargo test -p voxcast-core --no-default-features --target wasm32-unknown-unknown

step "core tests on wasm32 in headless Chromium"
CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_USE_BROWSER=1 \
  cargo test -p voxcast-core --no-default-features --target wasm32-unknown-unknown

# The cluster and end-to-end tests run the server as the native tests built it (test profile,
# opt-level 2): a release build of every dependency would add minutes and test nothing more.
export VOXCAST_TEST_PROFILE=test
export VOXCAST_SERVER_BIN=target/debug/voxcast
step "reliability: attacks, faults and load (quick)"
./scripts/reliability.sh --quick
step "cluster: 3 replicas sharing a volume store behind nginx, one killed under load"
PATH="$PATH:/usr/sbin" ./scripts/cluster-test.sh

if [ -x scripts/e2e.sh ]; then
  step "browser end-to-end test"
  ./scripts/e2e.sh
fi
echo
echo "all tests passed"
