# Sourced by scripts/test.sh, web/build.sh and scripts/wasm-bench.sh: how voxcast builds for
# wasm32, and the one wasm32 test build.
#
# The viewer's module is built with shared memory, so that the page and its render workers are
# threads of one program over one `WebAssembly.Memory` and hold one copy of the volume
# (web/src/shared.rs): wasm atomics and bulk memory, a shared, imported memory of at most 4 GiB
# (wasm32's whole address space), the TLS exports wasm-bindgen's thread support needs. Rust's
# standard library for wasm32 comes built without atomics, so it is rebuilt with them
# (`-Z build-std`, unstable): hence the pinned nightly below, for the wasm32 builds only (scripts/
# setup.sh installs it with its rust-src and wasm32 target); every native build is stable. With
# simd128 unless VOXCAST_WASM_SIMD=0 (web/build.sh): the core's four-lane sample path (glam's
# Vec4) as v128 instructions; without it the same code runs on scalar lanes and renders the same
# image.
# shellcheck disable=SC2034 # used by the scripts that source this file
wasm_toolchain=nightly-2026-05-20
wasm_features=+atomics,+bulk-memory,+mutable-globals
if [ "${VOXCAST_WASM_SIMD:-1}" = 1 ]; then wasm_features="$wasm_features,+simd128"; fi
wasm_rustflags="-C target-feature=$wasm_features -C link-arg=--shared-memory -C link-arg=--import-memory"
wasm_rustflags="$wasm_rustflags -C link-arg=--max-memory=4294967296"
for export in __wasm_init_tls __tls_size __tls_align __tls_base; do
  wasm_rustflags="$wasm_rustflags -C link-arg=--export=$export"
done
# Every wasm32 cargo command runs under `env "${wasm_env[@]}" cargo ...`: the toolchain, the
# standard library rebuilt, the flags above for wasm32 code only (host build scripts and proc
# macros are compiled as usual), and a target directory of its own: another toolchain shares no
# artifact with the native builds anyway, and a build there does not wait for the lock of theirs
# (the test suite runs it beside the reliability run, which builds natively).
wasm_target_dir="${CARGO_TARGET_DIR:-target}/wasm"
wasm_env=(RUSTUP_TOOLCHAIN="$wasm_toolchain" CARGO_UNSTABLE_BUILD_STD=panic_abort,std
  CARGO_TARGET_DIR="$wasm_target_dir"
  CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS="${CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUSTFLAGS:-} $wasm_rustflags")

# The one wasm32 test build of every crate whose tests run there (the core's shared tests, the
# formats' orientation and DICOM readers, the web crate's engine tests) and of the viewer's
# test-profile cdylib. Cargo unifies features over the packages of one invocation, so each
# invocation that names these same packages and features reuses that build; naming one package
# alone would resolve other features and compile the dependencies (and the core) for wasm32
# again. With the serde feature, as the viewer's crates enable it; without `parallel` (rayon),
# which wasm32 ignores.
wasm_tests=(-p voxcast-core -p voxcast-formats -p voxcast-web --no-default-features
  --features voxcast-core/serde --target wasm32-unknown-unknown)
# Its test targets: each crate's tests that run on wasm32 (the web crate's library tests are
# native `#[test]`s of its session logic).
wasm_test_targets=(--test shared --test readers --test engine)
