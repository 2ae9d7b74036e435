#!/usr/bin/env bash
# The portable lanes (the arrays every architecture but x86_64 runs, crate::lanes) built and
# tested on this x86_64 machine: the solver's unit tests, the lane-bits test among them, with
# `--cfg pfrac_portable_lanes`. Its own target directory, so the main build is not invalidated.
set -euo pipefail
cd "$(dirname "$0")/.."
RUSTFLAGS="${RUSTFLAGS:-} --cfg pfrac_portable_lanes" \
  cargo test --release -p pfrac-solver --lib --target-dir target/portable-lanes "$@"
