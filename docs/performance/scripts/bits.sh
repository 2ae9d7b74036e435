#!/bin/bash
# bits.sh OLD NEW: do two pfrac binaries step to the same bits? 60 × 30 ξ² uniform NH and SVK runs to t 40
# (a kicked seed, 2 threads) must give byte-identical tip.csv, and NEW's AVX baseline
# (PFRAC_ISA=baseline) must match its best ISA. Run from anywhere; writes under ${TMPDIR:-/tmp}.
# The runs take the default φ sub-steps (phi_scheme "euler"; the scene file says rkl1), so OLD
# must know the key (pfrac 0.5.0 on).
set -e
OLD=$(realpath "$1"); NEW=$(realpath "$2")
D=${TMPDIR:-/tmp}/pfrac-bits; rm -rf "$D"; mkdir -p "$D"
cd "$(dirname "$0")/../../.."
common="--set phi_scheme=euler --set h_far=0 --set lx=60 --set ly=30 --set h=0.25 --set t_end=40 --set seed_kink_angle=30.0 --set seed_kink_length=10.0 --threads 2"
svk="--set material=saint-venant-kirchhoff --set e_c=0.02 --set w_over_gamma0=3"
run() { "$1" run sweeps/paper/s1-fig1a-nh.toml --out "$D/$2" $common "${@:3}" >/dev/null 2>&1; }
run "$OLD" nh-old; run "$NEW" nh-new; PFRAC_ISA=baseline run "$NEW" nh-base
run "$OLD" svk-old $svk; run "$NEW" svk-new $svk
for k in nh svk; do
  echo "$k: $(wc -l < "$D/$k-old/tip.csv") rows"
  cmp "$D/$k-old/tip.csv" "$D/$k-new/tip.csv" && echo "$k: OLD == NEW"
done
cmp "$D/nh-new/tip.csv" "$D/nh-base/tip.csv" && echo "nh: NEW's baseline ISA == its best"
