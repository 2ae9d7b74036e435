#!/bin/bash
# count.sh: the lane operations per block of each path of a plain NH step (stepper::NH_OPS),
# counted with the counting lanes (--cfg pfrac_count_lanes) in their own target directory, so the
# main build is not invalidated; prints one line per path (add, mul, div, sqrt, other, load,
# store) and fails where NH_OPS is off them.
set -euo pipefail
cd "$(dirname "$0")/../../.."
RUSTFLAGS="${RUSTFLAGS:-} --cfg pfrac_count_lanes" \
  cargo test --release -p pfrac-solver --lib --target-dir target/count-lanes \
  -- nh_op_counts_are_the_table --nocapture
