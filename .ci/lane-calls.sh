#!/usr/bin/env bash
# lane-calls.sh BINARY: fails if the stepping kernel or a material law calls a SIMD intrinsic as a
# function. Lane arithmetic that LLVM leaves out of line (a closure, say) is compiled without the
# ISA module's target features, and every lane operation in it becomes a call: session 26's SVK
# ran at 0.65 of its speed that way, with the same bits, so no test could see it.
set -euo pipefail
bin=${1:-target/release/pfrac}
if ! command -v objdump >/dev/null; then
  echo "lane-calls: no objdump; skipped"
  exit 0
fi
hits=$(objdump -d --no-show-raw-insn -C "$bin" |
  awk '/^[0-9a-f]+ <.*>:$/ {fn = $0} /call.*core::core_arch::/ && fn ~ /stepper::isa_|material::/ {print fn}' |
  sort | uniq -c)
if [ -n "$hits" ]; then
  echo "lane-calls: SIMD intrinsics called as functions from the kernel or a law:"
  echo "$hits"
  exit 1
fi
echo "lane-calls: no intrinsic calls in the kernel or the laws"
