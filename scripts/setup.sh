#!/usr/bin/env bash
# Installs everything the build and the tests need on a fresh machine of this kind (Debian,
# rustup, Node 20). Idempotent: each step is skipped when already done.
#
#   scripts/setup.sh [PART...]    PART: rust, system, npm (default: all three)
#
# rust: the wasm32 builds' pinned nightly and the pinned wasm-bindgen-cli; system: Chromium, ChromeDriver and
# nginx from apt (one install; VOXCAST_SKIP_BROWSER=1 leaves the browser out); npm: the
# end-to-end tests' packages. The parts are independent, so the test suite runs `system` and
# `npm` (network and disk) beside the compilation of `rust` and the native tests.
set -euo pipefail
cd "$(dirname "$0")/.."

WASM_BINDGEN_VERSION=$(sed -n 's/^wasm-bindgen = "=\(.*\)"/\1/p' Cargo.toml)
SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then SUDO=sudo; fi
# Another apt client (or a second part of this script) may hold the lock for a while.
APT=(apt-get -o DPkg::Lock::Timeout=600 -qq)

step() { printf '\n== %s\n' "$*"; }

setup_rust() {
  # The wasm32 builds' pinned nightly (scripts/wasm-tests.sh: shared memory needs the standard
  # library rebuilt with atomics), with its sources, the wasm32 target and clippy (the suite
  # lints the wasm32-only code as it compiles).
  # shellcheck source=wasm-tests.sh
  . scripts/wasm-tests.sh
  step "rust $wasm_toolchain: rust-src, clippy, target wasm32-unknown-unknown"
  if ! rustup run "$wasm_toolchain" rustc --print sysroot >/dev/null 2>&1 ||
    ! rustup component list --toolchain "$wasm_toolchain" --installed 2>/dev/null | grep -q '^rust-src' ||
    ! rustup component list --toolchain "$wasm_toolchain" --installed 2>/dev/null | grep -q '^clippy' ||
    ! rustup target list --toolchain "$wasm_toolchain" --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
    rustup toolchain install "$wasm_toolchain" --profile minimal --component rust-src,clippy --target wasm32-unknown-unknown
  fi

  step "wasm-bindgen-cli $WASM_BINDGEN_VERSION"
  if ! wasm-bindgen --version 2>/dev/null | grep -q " $WASM_BINDGEN_VERSION\$"; then
    # No --locked: one locked dependency is not served by this machine's registry. --debug: a
    # cold install then takes about half the compile time of a release build, and the tools
    # spend most of their time in Node or Chromium running the tests, not in their own code.
    # --no-default-features: no TLS (rustls and its crypto), which only downloads of drivers
    # need; the runner talks to Node and to ChromeDriver on 127.0.0.1 (42 s against 72 s cold).
    # No debug info in that build: 100 against 132 CPU-s cold (the median of two installs each).
    CARGO_PROFILE_DEV_DEBUG=0 cargo install wasm-bindgen-cli --debug --no-default-features --version "=$WASM_BINDGEN_VERSION"
  fi
}

setup_system() {
  local want=()
  if [ "${VOXCAST_SKIP_BROWSER:-0}" != 1 ]; then
    command -v chromium >/dev/null || want+=(chromium)
    command -v chromedriver >/dev/null || want+=(chromium-driver)
  fi
  local nginx_new=0
  if ! command -v nginx >/dev/null && [ ! -x /usr/sbin/nginx ]; then want+=(nginx); nginx_new=1; fi
  # A real DICOMweb archive for the PACS test, run as the user on 127.0.0.1 (the package's own
  # service is not wanted; the test starts its own with a temporary configuration).
  [ -x /usr/sbin/Orthanc ] || want+=(orthanc)
  [ -f /usr/share/orthanc/plugins/libOrthancDicomWeb.so ] || want+=(orthanc-dicomweb)
  step "apt packages: ${want[*]:-none missing} (nginx is the cluster test's load balancer, Orthanc the DICOMweb test's archive; both run as the user)"
  if [ ${#want[@]} -gt 0 ]; then
    $SUDO "${APT[@]}" update
    DEBIAN_FRONTEND=noninteractive $SUDO "${APT[@]}" install -y "${want[@]}" >/dev/null
  fi
  if [ "$nginx_new" = 1 ]; then
    # The package starts a system service on port 80; the cluster runs its own nginx instead.
    if command -v systemctl >/dev/null; then $SUDO systemctl disable --now nginx >/dev/null 2>&1 || true; fi
    $SUDO nginx -s stop >/dev/null 2>&1 || true
  fi
  # Where the package started its own archive, it is stopped (its ports stay free).
  if command -v systemctl >/dev/null; then $SUDO systemctl disable --now orthanc >/dev/null 2>&1 || true; fi
}

setup_npm() {
  if [ "${VOXCAST_SKIP_BROWSER:-0}" != 1 ] && [ -f tests/e2e/package.json ]; then
    step "npm packages for the end-to-end tests"
    (cd tests/e2e && { [ -d node_modules ] || npm ci --no-audit --no-fund --loglevel=error; })
  fi
}

parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(rust system npm)
for part in "${parts[@]}"; do
  case "$part" in
    rust) setup_rust ;;
    system) setup_system ;;
    npm) setup_npm ;;
    *) echo "setup.sh: unknown part '$part' (rust, system or npm)" >&2; exit 2 ;;
  esac
done
echo "setup done: ${parts[*]}"
