#!/usr/bin/env bash
# Installs everything the build and the tests need on a fresh machine of this kind (Debian,
# rustup, Node 20). Idempotent: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

WASM_BINDGEN_VERSION=$(sed -n 's/^wasm-bindgen = "=\(.*\)"/\1/p' Cargo.toml)
SUDO=""
if [ "$(id -u)" != 0 ] && command -v sudo >/dev/null; then SUDO=sudo; fi

step() { printf '\n== %s\n' "$*"; }

step "rust target wasm32-unknown-unknown"
rustup target list --installed | grep -qx wasm32-unknown-unknown || rustup target add wasm32-unknown-unknown

step "wasm-bindgen-cli $WASM_BINDGEN_VERSION"
if ! wasm-bindgen --version 2>/dev/null | grep -q " $WASM_BINDGEN_VERSION\$"; then
  # No --locked: one locked dependency is not served by this machine's registry.
  cargo install wasm-bindgen-cli --version "=$WASM_BINDGEN_VERSION"
fi

if [ "${VOXCAST_SKIP_BROWSER:-0}" != 1 ]; then
  step "chromium and chromedriver"
  if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium chromium-driver >/dev/null
  fi
  if [ -f tests/e2e/package.json ]; then
    step "npm packages for the end-to-end tests"
    (cd tests/e2e && { [ -d node_modules ] || npm install --no-audit --no-fund --loglevel=error; })
  fi
fi
step "nginx (the cluster test's load balancer, Debian's package; run as the user, no service)"
if ! command -v nginx >/dev/null && [ ! -x /usr/sbin/nginx ]; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq nginx >/dev/null
  # The package starts a system service on port 80; the cluster runs its own nginx instead.
  if command -v systemctl >/dev/null; then $SUDO systemctl disable --now nginx >/dev/null 2>&1 || true; fi
  $SUDO nginx -s stop >/dev/null 2>&1 || true
fi
echo "setup done"
