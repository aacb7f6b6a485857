#!/usr/bin/env bash
# Every test: the Rust workspace (cargo test), then the Python package built from this
# checkout (maturin, through pip) and its pytest suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# One feature cache for the Rust and the Python tests, so each room is encoded once.
# (An absolute path: the Rust tests run in their crate's folder.)
export NAVMEM_TEST_CACHE="${NAVMEM_TEST_CACHE:-${CARGO_TARGET_DIR:-target}/test-feature-cache}"
case "$NAVMEM_TEST_CACHE" in /*) ;; *) NAVMEM_TEST_CACHE="$PWD/$NAVMEM_TEST_CACHE" ;; esac

# Every test, the slow ones (#[ignore = "slow ..."]) included; `cargo test --workspace` alone
# is the fast subset (docs/testing.md).
cargo test --workspace --locked -- --include-ignored

python3 -m pip install --quiet --disable-pip-version-check -r python/requirements-test.txt
# The dev profile (optimised, see Cargo.toml) reuses most of what cargo test built.
MATURIN_PEP517_ARGS="--profile dev" \
  python3 -m pip install --quiet --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps ./python
NAVMEM_BIN="${CARGO_TARGET_DIR:-target}/debug/navmem" python3 -m pytest -q --durations=5 python/tests
