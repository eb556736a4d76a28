#!/usr/bin/env bash
# The whole test suite: set-up, then the native tests (compiled with clippy's lints), seconds of
# fuzzing beside the quick reliability run, the core's tests on wasm32 in Node and in headless
# Chromium, the cluster run, and the browser end-to-end test when the viewer is present.
#
# The set-up's network-bound parts (apt, npm) run in the background from the start, and so does
# the one compiled tool (wasm-bindgen-cli), beside the format check and the native tests; each is
# waited for just before the first step that needs it. Every step's time is printed at the end.
# Each crate is compiled once for each target it runs on (see the comments below): on this
# 2-core machine the cold suite is mostly compilation.
set -euo pipefail
cd "$(dirname "$0")/.."
# A cold build gains nothing from incremental compilation's bookkeeping.
if [ -n "${CI:-}" ]; then export CARGO_INCREMENTAL=0; fi

mkdir -p target
suite_start=$SECONDS
step_name=""
step_start=$SECONDS
timings=()
end_step() {
  if [ -n "$step_name" ]; then timings+=("$(printf '%5d s  %s' $((SECONDS - step_start)) "$step_name")"); fi
  step_name=""
}
step() {
  end_step
  step_name="$*"
  step_start=$SECONDS
  printf '\n== %s\n' "$*"
}
report_times() {
  end_step
  printf '\n== step times (total %d s)\n' $((SECONDS - suite_start))
  printf '%s\n' "${timings[@]}"
}
trap report_times EXIT

# Background set-up; `wait_for NAME` prints its log and fails the suite if it failed. Each part
# writes its exit status to a file when it ends, so a subshell can wait for it too.
declare -A setup_pid
start_setup() { # name part...
  local name=$1
  shift
  rm -f "target/setup-$name.rc"
  (
    status=0
    ./scripts/setup.sh "$@" > "target/setup-$name.log" 2>&1 || status=$?
    echo "$status" > "target/setup-$name.rc"
  ) &
  setup_pid[$name]=$!
}
wait_for() {
  local name=$1 status
  [ -n "${setup_pid[$name]:-}" ] || return 0
  while [ ! -s "target/setup-$name.rc" ]; do sleep 1; done
  status=$(cat "target/setup-$name.rc")
  unset "setup_pid[$name]"
  cat "target/setup-$name.log"
  if [ "$status" -ne 0 ]; then
    echo "set-up ($name) failed with status $status" >&2
    exit "$status"
  fi
}
step "set-up in the background: apt and npm packages; the wasm32 build's pinned nightly and wasm-bindgen-cli"
start_setup system system npm
start_setup rust rust

step "format"
cargo fmt --all -- --check

# Lints as the crates compile: clippy-driver wraps rustc for the workspace's own crates in every
# build of the suite (as `cargo clippy` does for its check build; warnings denied), so that each
# crate is compiled once, linted, rather than checked by clippy and then compiled again. Every
# later step builds with the same wrapper, so it reuses these builds.
export RUSTC_WORKSPACE_WRAPPER=clippy-driver
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
step "native tests, compiled with the lints (clippy, warnings denied)"
# Tests that need ../shared/data list themselves here when it is missing (they fail under CI).
skip_log="$PWD/target/voxcast-skipped-tests.txt"
rm -f "$skip_log"
cargo test --workspace --quiet --no-fail-fast --no-run
# The studies' quick runs (each a test named below, in a `quick` test target) and the kernel
# benchmarks' test mode spend most of a minute on one core: they run beside the other tests,
# which skip them by exact name (a renamed one runs in both), and their output follows.
beside=(quick_mode_writes_a_complete_report_whose_counters_add_up quick_mode_writes_a_complete_report
  quick_run_writes_a_report_with_every_section_and_table)
# The DICOMweb test against a real Orthanc runs once the background set-up has installed it.
orthanc_test=dicomweb::a_real_orthanc_archive_is_searched_and_its_series_opens_as_its_upload
skips=(--skip "$orthanc_test")
for t in "${beside[@]}"; do skips+=(--skip "$t"); done
cargo test --workspace --quiet --no-fail-fast --test quick --bench kernels > target/tests-beside.log 2>&1 &
beside_pid=$!
native_status=0
cargo test --workspace --quiet --no-fail-fast --lib --bins --test '*' -- --exact "${skips[@]}" || native_status=$?
cargo test --workspace --quiet --doc || native_status=$?
wait "$beside_pid" || native_status=$?
echo "== the studies' quick runs and the kernel benchmarks' test mode (beside the other tests)"
cat target/tests-beside.log
[ "$native_status" -eq 0 ] || exit "$native_status"
if [ -s "$skip_log" ]; then
  echo "== tests skipped for missing data:"
  cat "$skip_log"
fi

# The cluster and end-to-end tests run the server as the native tests built it (test profile: the
# core at opt-level 2, the rest at 1): a release build would add minutes and test nothing more.
export VOXCAST_TEST_PROFILE=test
export VOXCAST_SERVER_BIN=target/debug/voxcast
export CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner
# The runner gives a headless browser run 20 s in all by default (WASM_BINDGEN_TEST_TIMEOUT);
# the core suite takes about 15 s on this machine and more on a slower one, which failed CI.
export WASM_BINDGEN_TEST_TIMEOUT=${WASM_BINDGEN_TEST_TIMEOUT:-600}
# The wasm32 tests: the core's shared tests (core/tests/shared: its unit tests are native
# #[test]s), the formats' orientation and DICOM readers (the viewer parses dropped files there)
# and the web crate's engine, from one build (scripts/wasm-tests.sh: shared memory, simd128, as
# the viewer ships) that the suite's viewer build (scripts/e2e.sh) links too, so the core is
# compiled for wasm32 once.
# shellcheck source=wasm-tests.sh
. scripts/wasm-tests.sh
# The quick reliability run is mostly fixed-length phases of load that leave the CPU part idle,
# and its rows with a time bound are reported, not asserted, in quick mode: the fuzzing and the
# wasm32 test build run beside it (their output after; the wasm32 build has a target directory
# of its own, so neither waits for the other's lock), so contention changes the quick report's
# figures, not its verdict.
step "beside each other: the quick reliability run (attacks, faults, load), fuzzing every parser 2 s a target (libFuzzer without ASan; zero crashes), and the wasm32 test build (core, formats, web; shared memory, simd128)"
# The fuzz crate is a workspace of its own, not linted here.
env -u RUSTC_WORKSPACE_WRAPPER -u CLIPPY_ARGS FUZZ_SANITIZER=none FUZZ_QUICK=1 ./scripts/fuzz.sh 2 > target/fuzz-beside.log 2>&1 &
fuzz_pid=$!
# The wasm32 build needs the pinned nightly and wasm-bindgen-cli (the background set-up).
(wait_for rust && env "${wasm_env[@]}" cargo test "${wasm_tests[@]}" "${wasm_test_targets[@]}" --no-run) \
  > target/wasm-build-beside.log 2>&1 &
wasm_build_pid=$!
beside_status=0
./scripts/reliability.sh --quick || beside_status=$?
wait "$fuzz_pid" || beside_status=$?
echo "== fuzzing (beside the reliability run)"
cat target/fuzz-beside.log
wasm_build_status=0
wait "$wasm_build_pid" || wasm_build_status=$?
echo "== the wasm32 test build (beside the reliability run), with the set-up it waited for"
cat target/wasm-build-beside.log
[ "$beside_status" -eq 0 ] || exit "$beside_status"
[ "$wasm_build_status" -eq 0 ] || exit "$wasm_build_status"
# Its set-up was waited for in the subshell; this shell notes it done.
unset "setup_pid[rust]"

# Each run in Node is one thread: the core's runs beside the other two.
step "wasm32 tests in Node: the core's beside the formats' readers' and the web crate's"
env "${wasm_env[@]}" cargo test "${wasm_tests[@]}" --test shared > target/wasm-node-core.log 2>&1 &
node_core_pid=$!
node_status=0
env "${wasm_env[@]}" cargo test "${wasm_tests[@]}" --test readers --test engine || node_status=$?
wait "$node_core_pid" || node_status=$?
echo "== the core's tests on wasm32 in Node (beside the others)"
cat target/wasm-node-core.log
[ "$node_status" -eq 0 ] || exit "$node_status"

step "waiting for Chromium, ChromeDriver, nginx, Orthanc and the npm packages"
wait_for system

step "DICOMweb against a real archive: Orthanc with its DICOMweb plugin, run as the user on 127.0.0.1"
# --workspace: the native step's feature set, so nothing is compiled again.
cargo test --quiet --workspace --test api -- --exact "$orthanc_test"

step "wasm32 tests (the same build) in headless Chromium: the core's and the web crate's"
CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_USE_BROWSER=1 \
  env "${wasm_env[@]}" cargo test "${wasm_tests[@]}" --test shared --test engine

step "cluster: 3 replicas sharing a volume store behind nginx, one killed under load"
# Phases of 4 s at 32 renders a second: the default's request counts in half its time.
CLUSTER_TEST_SECONDS=4 CLUSTER_TEST_RATE=32 PATH="$PATH:/usr/sbin" ./scripts/cluster-test.sh

if [ -x scripts/e2e.sh ]; then
  step "browser end-to-end test"
  ./scripts/e2e.sh
fi
end_step
echo
echo "all tests passed"
