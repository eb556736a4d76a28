# Sourced by scripts/test.sh and web/build.sh: the one wasm32 test build of every crate whose
# tests run there (the core's shared tests, the formats' orientation and DICOM readers, the web
# crate's engine tests) and of the viewer's test-profile cdylib. Cargo unifies features over the
# packages of one invocation, so each invocation that names these same packages and features
# reuses that build; naming one package alone would resolve other features and compile the
# dependencies (and the core) for wasm32 again. With the serde feature, as the viewer's crates
# enable it; without `parallel` (rayon), which wasm32 ignores.
# shellcheck disable=SC2034 # used by the scripts that source this file
wasm_tests=(-p voxcast-core -p voxcast-formats -p voxcast-web --no-default-features
  --features voxcast-core/serde --target wasm32-unknown-unknown)
# Its test targets: each crate's tests that run on wasm32 (the web crate's library tests are
# native `#[test]`s of its session logic).
wasm_test_targets=(--test shared --test readers --test engine)
