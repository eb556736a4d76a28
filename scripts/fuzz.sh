#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser with libFuzzer: cargo fuzz with AddressSanitizer on the
# nightly toolchain, or the stable toolchain without a sanitizer (debug assertions and overflow
# checks on either way).
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [--doc] [TARGET...]    FUZZ_JOBS=N targets at a time (default: the cores)
#
# SECONDS_PER_TARGET defaults to 60 (the test suite runs a few). FUZZ_SANITIZER=none (what the
# test suite sets) fuzzes without AddressSanitizer, built on the stable toolchain with the same
# coverage instrumentation cargo fuzz applies (the sanitizer-coverage `-C` flags are stable), so
# the suite installs neither nightly nor cargo-fuzz: every crate the targets fuzz forbids
# `unsafe`, so ASan guards only dependencies' unsafe code; panics, overflow checks, timeouts and
# the RSS limit apply either way. The default is address (ASan, cargo fuzz on nightly), as --doc
# runs use. For each target the seed corpus is
# built in fuzz/corpus/<target>/ (kept between runs, git-ignored) from the committed synthetic
# seeds in fuzz/seeds/<target>/ and, when ../shared/data is present, from the headers of the real
# volumes (never copied into the repository). Any crash, panic, leak, timeout (10 s an input) or
# out-of-memory (2 GB) fails the script; the input is left in fuzz/artifacts/<target>/ and must
# become a regression test in formats/tests/. The figures go to fuzz/report.md; with --doc also
# to docs/reliability-fuzzing.md (the "## Fuzzing" section of docs/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."

secs=60
doc=0
targets=()
for a in "$@"; do
  case "$a" in
    --doc) doc=1 ;;
    ''|*[!0-9]*) targets+=("$a") ;;
    *) secs="$a" ;;
  esac
done
all=(nrrd nifti metaimage vtk_legacy vtkjs npy npz raw gzip detect vxcv params_query params_json dicom zarr)
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")

sanitizer=${FUZZ_SANITIZER:-address}
host=$(rustc -vV | sed -n 's/^host: //p')
fuzz_target_dir=fuzz/target
case "$sanitizer" in
  address)
    sanitizer_note="libFuzzer with AddressSanitizer"
    # The nightly toolchain (AddressSanitizer needs -Z flags) and cargo-fuzz itself.
    if ! rustup toolchain list | grep -q '^nightly'; then
      RUSTUP_AUTO_INSTALL=1 rustup toolchain install nightly --profile minimal
    fi
    if ! command -v cargo-fuzz > /dev/null; then
      cargo install cargo-fuzz --locked
    fi
    toolchain_note="$(cargo +nightly --version)"
    echo "building the fuzz targets (nightly, sanitizer: address, debug assertions)"
    cargo +nightly fuzz build -s address > fuzz/build.log 2>&1 || { tail -40 fuzz/build.log; exit 1; }
    fuzz_bin() { echo "$fuzz_target_dir/$host/release/$1"; }
    ;;
  none)
    sanitizer_note="libFuzzer without a sanitizer (FUZZ_SANITIZER=none)"
    toolchain_note="$(cargo --version)"
    quick_dir=""
    if [ "${FUZZ_QUICK:-0}" = 1 ]; then quick_dir="-quick"; fi
    echo "building the fuzz targets (stable, coverage instrumentation, no sanitizer, debug assertions)"
    # The flags cargo fuzz sets for `-s none`; --target keeps them off build scripts and proc macros.
    # FUZZ_QUICK=1 (the test suite's seconds-long runs) builds unoptimised without debug info:
    # the same instrumented targets in under half the build time of opt-level 1 (most of it the
    # core, which the parsers' types come from), at fewer executions a second.
    if [ "${FUZZ_QUICK:-0}" = 1 ]; then export CARGO_PROFILE_RELEASE_OPT_LEVEL=0 CARGO_PROFILE_RELEASE_DEBUG=0; fi
    RUSTFLAGS="--cfg fuzzing -Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares -Cdebug-assertions -Coverflow-checks" \
      cargo build --manifest-path fuzz/Cargo.toml --release --target "$host" --target-dir "$fuzz_target_dir/stable$quick_dir" \
      --bins > fuzz/build.log 2>&1 || { tail -40 fuzz/build.log; exit 1; }
    fuzz_bin() { echo "$fuzz_target_dir/stable$quick_dir/$host/release/$1"; }
    if [ "${FUZZ_QUICK:-0}" = 1 ]; then sanitizer_note="$sanitizer_note, built at opt-level 0 (FUZZ_QUICK=1)"; fi
    ;;
  *) echo "FUZZ_SANITIZER must be address or none, not $sanitizer" >&2; exit 2 ;;
esac

# Seeds: committed synthetic files, then the first 64 KiB of real files where they exist.
data=../shared/data
seed() { # target name file [bytes]
  local dir="fuzz/corpus/$1" src="$3"
  [ -f "$src" ] || return 0
  head -c "${4:-65536}" "$src" > "$dir/real-$2"
}
for t in "${targets[@]}"; do
  mkdir -p "fuzz/corpus/$t"
  cp fuzz/seeds/"$t"/* "fuzz/corpus/$t/" 2> /dev/null || true
done
if [ -d "$data" ]; then
  mkdir -p fuzz/corpus/{nrrd,nifti,metaimage,vtk_legacy,vtkjs,detect}
  seed nrrd cthead-nhdr "$data/ct-head/CThead.nhdr"
  seed nrrd flair "$data/mri-flair/FLAIR.nrrd"
  seed nifti chris-t1 "$data/mri-head-t1/chris_t1.nii.gz"
  seed metaimage headmr-mhd "$data/mri-head-small/HeadMRVolume.mhd"
  seed vtk_legacy ironprot "$data/ironprot/ironProt.vtk"
  if [ -f "$data/ct-headsq-vtkjs/index.json" ]; then
    array=$(find "$data/ct-headsq-vtkjs/data" -type f | head -1)
    { cat "$data/ct-headsq-vtkjs/index.json"; printf '\0'; head -c 16384 "$array"; } > fuzz/corpus/vtkjs/real-headsq
  fi
  { printf '\001'; head -c 65536 "$data/mri-flair/FLAIR.nrrd"; } > fuzz/corpus/detect/real-flair 2> /dev/null || true
  { printf '\004'; head -c 65536 "$data/mri-head-t1/chris_t1.nii.gz"; } > fuzz/corpus/detect/real-t1 2> /dev/null || true
  seeds_note="committed synthetic seeds plus the first 64 KiB of the real volumes of ../shared/data"
else
  seeds_note="committed synthetic seeds only (../shared/data absent)"
fi

report=fuzz/report.md
rows=()
failed=()
# Each libFuzzer process runs on one core: FUZZ_JOBS targets at a time (default: one a core).
jobs=${FUZZ_JOBS:-$(nproc)}
fuzz_one() { # target: runs it, leaves its log and exit status
  local t=$1 status=0
  mkdir -p "fuzz/artifacts/$t"
  "$(fuzz_bin "$t")" "fuzz/corpus/$t" -artifact_prefix="fuzz/artifacts/$t/" \
    -max_total_time="$secs" -max_len=65536 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=2048 \
    -print_final_stats=1 > "fuzz/run-$t.log" 2>&1 || status=$?
  echo "$status" > "fuzz/run-$t.status"
}
running=0
for t in "${targets[@]}"; do
  echo "== fuzz $t for ${secs} s"
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
  fuzz_one "$t" &
  running=$((running + 1))
done
wait
for t in "${targets[@]}"; do
  log="fuzz/run-$t.log"
  status=$(cat "fuzz/run-$t.status" 2> /dev/null || echo 1)
  echo "== $t"
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$log" | grep -E 'cov: ' | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<< "$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<< "$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\)\/.*/\1/p' <<< "$last")
  rate=$(sed -n 's/.* exec\/s: \([0-9]*\).*/\1/p' <<< "$last")
  rss=$(sed -n 's/^stat::peak_rss_mb: *//p' "$log" | tail -1)
  crashes=0
  if [ "$status" -ne 0 ]; then
    crashes=1
    failed+=("$t")
    grep -E 'panicked|ERROR|SUMMARY|Test unit written|artifact' "$log" | head -20 || true
  fi
  echo "   execs ${execs:-?}, cov ${cov:-?}, ft ${ft:-?}, corpus ${corp:-?}, status $status"
  rows+=("| \`$t\` | ${execs:-?} | ${rate:-?} | ${cov:-?} | ${ft:-?} | ${corp:-?} | ${rss:-?} | $crashes |")
done

{
  echo "## Fuzzing"
  echo
  echo "Generated by \`scripts/fuzz.sh $secs --doc\` on $(date -u +%Y-%m-%d) at commit"
  echo "\`$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- core/src formats/src request/src fuzz || echo '+changes')\`,"
  echo "$toolchain_note, load average $(cut -d' ' -f1-3 /proc/loadavg) (2 cores shared)."
  echo "Each target ran ${secs} s, ${jobs} at a time, under cargo fuzz ($sanitizer_note, debug assertions"
  echo "and overflow checks on; inputs up to 64 KiB, 10 s and 2 GB each), from $seeds_note."
  echo "\`cov\` is libFuzzer's count of covered edges (all instrumented code the target reaches,"
  echo "dependencies such as flate2, zip, serde_json included), \`ft\` its count of features"
  echo "(edges with hit-count buckets); \`corpus\` the inputs kept."
  echo
  echo "| target | executions | exec/s | cov | ft | corpus | peak RSS MB | crashes |"
  echo "|---|---|---|---|---|---|---|---|"
  printf '%s\n' "${rows[@]}"
  echo
  echo "Targets (\`fuzz/fuzz_targets/\`): \`nrrd\`, \`metaimage\` (any data file a header names is"
  echo "the input itself), \`nifti\`, \`vtk_legacy\`, \`vtkjs\` (JSON, a NUL, then the array file),"
  echo "\`npy\`, \`npz\` (zip framing), \`dicom\` (1 to 4 files cut from the input, and the input as a zip), \`zarr\` (a store of"
  echo "files cut from the input, and the input as a zipped store), \`raw\` (8 bytes choose dims, type, byte order, header"
  echo "bytes and spacing), \`gzip\` (the input as the gzip stream of a NIfTI, raw, NRRD and"
  echo "MetaImage file), \`detect\` (detection and dispatch by name and magic, as an upload),"
  echo "\`vxcv\` (the one decoder of the compact volume form, \`voxcast_formats::vxcv\`, and the round"
  echo "trip of what it accepts), \`params_query\` and \`params_json\` (the render request readers the"
  echo "server and the viewer share, through \`RenderRequest::parse\`, \`resolve_transfer\` and"
  echo "\`canonical\`)."
  echo
  echo "Crashes in this run: ${#failed[@]} target(s)${failed[*]:+ (${failed[*]})}. A run with a crash fails; its input"
  echo "is kept in \`fuzz/artifacts/<target>/\` and becomes a regression test in \`formats/tests/\`."
  echo "The parser attacks of issue 12 (found by hand, before the fuzzer) are the regression tests of"
  echo "\`formats/tests/readers/attacks.rs\`; the seeds include two of them (\`nrrd/attack_pattern\`,"
  echo "\`npy/attack_descr\`)."
} > "$report"

if [ "$doc" = 1 ]; then
  mkdir -p docs
  cp "$report" docs/reliability-fuzzing.md
  echo "wrote docs/reliability-fuzzing.md"
fi
cat "$report"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzzing found crashes in: ${failed[*]} (inputs in fuzz/artifacts/)" >&2
  exit 1
fi
echo "fuzzing: no crashes in ${#targets[@]} targets"
