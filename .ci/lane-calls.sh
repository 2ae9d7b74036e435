#!/usr/bin/env bash
# lane-calls.sh BINARY: fails if solver code calls a SIMD intrinsic as a function. Lane arithmetic
# that LLVM leaves out of line (a closure, say) is compiled without the ISA module's target
# features, and every lane operation in it becomes a call: session 26's SVK ran at 0.65 of its
# speed that way, with the same bits, so no test could see it. Allowed: the once-a-step driver
# (`Stepper::step`) and the once-a-column measurement accumulator (`CellAcc::new`/`finish`).
set -euo pipefail
bin=${1:-target/release/pfrac}
if ! command -v objdump >/dev/null; then
  echo "lane-calls: no objdump; skipped"
  exit 0
fi
hits=$(objdump -d --no-show-raw-insn -C "$bin" |
  awk '/^[0-9a-f]+ <.*>:$/ {fn = $0}
       /call.*core::core_arch::/ && fn ~ /pfrac_solver::/ &&
         fn !~ /stepper::(.*::)?Stepper<M>::step>:$/ && fn !~ /stepper::(.*::)?CellAcc::(new|finish)>:$/ {print fn}' |
  sort | uniq -c)
if [ -n "$hits" ]; then
  echo "lane-calls: SIMD intrinsics called as functions from solver code:"
  echo "$hits"
  exit 1
fi
echo "lane-calls: no intrinsic calls in solver code outside Stepper::step and CellAcc"
