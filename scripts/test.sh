#!/usr/bin/env bash
# The test command (README): installs what the tests need when it is missing, then runs the
# format check, clippy with -D warnings, every test in the `ci` profile (release speed with
# debug assertions), and each benchmark once at a smoke size so none can rot.
#
# Usage: scripts/test.sh            everything
#        scripts/test.sh --no-setup skip installing system packages and validators
set -euo pipefail
cd "$(dirname "$0")/.."

setup=1
for arg in "$@"; do
  case "$arg" in
    --no-setup) setup=0 ;;
    *) echo "unknown option: $arg" >&2; exit 2 ;;
  esac
done

say() { printf '\n== %s\n' "$*"; }

if [ "$setup" = 1 ]; then
  say "set-up"
  # Mesa lavapipe: a Vulkan driver on the CPU, so the renderer tests have an adapter.
  missing=()
  ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || missing+=(mesa-vulkan-drivers)
  ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1' || missing+=(libvulkan1)
  if [ "${#missing[@]}" -gt 0 ]; then
    echo "installing ${missing[*]}"
    sudo_cmd=""
    [ "$(id -u)" = 0 ] || sudo_cmd="sudo"
    $sudo_cmd apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
  # Validators that check the exports: the Khronos glTF validator (npm) and Pixar's USD (PyPI).
  if [ -f tools/validators/package.json ] && [ ! -d tools/validators/node_modules/gltf-validator ]; then
    echo "installing gltf-validator"
    (cd tools/validators && npm ci --no-audit --no-fund --silent)
  fi
  # three.js, whose GLTFLoader and AnimationMixer play the glTF export in a test.
  if [ ! -d tools/clients/three/node_modules/three ]; then
    echo "installing three.js"
    (cd tools/clients/three && npm ci --no-audit --no-fund --silent)
  fi
  if ! python3 -c 'import pxr' >/dev/null 2>&1; then
    echo "installing usd-core"
    python3 -m pip install --quiet --disable-pip-version-check usd-core==26.11
  fi
  # Blender as a Python module (PyPI bpy, which needs CPython 3.13) in a virtual environment
  # of its own: a test imports the exports with Blender's own importers.
  if [ ! -x target/clients/bpy/bin/python ] || ! target/clients/bpy/bin/python -c 'import bpy' >/dev/null 2>&1; then
    # The first CPython 3.13 that runs (a pyenv shim on PATH may name a version that is not
    # the selected one, so each candidate is tried).
    py313=""
    for candidate in "$(command -v python3.13 || true)" \
        "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.13*/bin/python3.13 /usr/local/bin/python3.13; do
      if [ -n "$candidate" ] && [ -x "$candidate" ] \
          && "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 13)' >/dev/null 2>&1; then
        py313="$candidate"
        break
      fi
    done
    if [ -n "$py313" ]; then
      echo "installing bpy 5.2.3 (Blender as a Python module) with $py313"
      rm -rf target/clients/bpy
      # A failed install (no network, no wheel for this platform) skips the Blender checks
      # with their printed reason rather than stopping every other check.
      { "$py313" -m venv target/clients/bpy \
          && target/clients/bpy/bin/python -m pip install --quiet --disable-pip-version-check bpy==5.2.3; } \
        || { echo "bpy could not be installed: the Blender import checks will be skipped"; rm -rf target/clients/bpy; }
    else
      echo "no CPython 3.13 interpreter here: the Blender import test will be skipped"
    fi
  fi
  # The Open Job Description command line, which checks and runs `tessera farm`'s jobs.
  if ! python3 -m openjd --version >/dev/null 2>&1; then
    echo "installing openjd-cli"
    python3 -m pip install --quiet --disable-pip-version-check openjd-cli==0.8.0
  fi
fi

say "cargo fmt --check"
cargo fmt --all -- --check
# embed/ is its own workspace (an embedder of the facade), so --all does not reach it.
cargo fmt --manifest-path embed/Cargo.toml -- --check

say "cargo clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings

say "cargo test (ci profile, with benchmark smoke runs)"
export TESSERA_BENCH_SMOKE=1
cargo test --workspace --profile ci --all-targets --no-fail-fast
cargo test --workspace --profile ci --doc

say "embed: the facade from outside the workspace"
# The workspace's target folder and the root lock's versions (copied in; cargo prunes what
# the facade does not use): only the small crate compiles, and nothing is fetched.
cp Cargo.lock embed/Cargo.lock
CARGO_TARGET_DIR="$PWD/target" cargo run --profile ci --offline --manifest-path embed/Cargo.toml

say "fuzz targets: a few seconds each"
# Built like embed/ (the root lock copied in, the shared target folder), without a sanitizer:
# libFuzzer then mutates blind, which is enough to keep every target building and running.
# The real runs are `cargo +nightly fuzz run TARGET` (fuzz/Cargo.toml).
cp Cargo.lock fuzz/Cargo.lock
CARGO_TARGET_DIR="$PWD/target" cargo build --profile ci --manifest-path fuzz/Cargo.toml --bins
seeds="$(mktemp -d)"
cp assets/*.toml "$seeds/"
for target in ply obj off gltf tessellation tracks scene; do
  corpus="$(mktemp -d)"
  [ "$target" = scene ] && cp "$seeds"/*.toml "$corpus/"
  "target/ci/$target" -max_total_time=3 -rss_limit_mb=2048 -max_len=65536 "$corpus" 2>"$corpus.log" \
    || { tail -n 40 "$corpus.log"; echo "fuzz target $target failed" >&2; exit 1; }
  echo "$target: $(grep -o 'Done [0-9]* runs' "$corpus.log" || echo 'ran')"
  rm -rf "$corpus" "$corpus.log"
done
rm -rf "$seeds"

say "all checks passed"
