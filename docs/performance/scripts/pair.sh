#!/bin/bash
# pair.sh A B [ROUNDS] [extra bench args]: two pfrac binaries timed at the same time, one on each
# of cores 0 and 1 (taskset), then swapped, so that both see the same neighbours; prints each
# round's Mcell/s and the ratio B/A. NH, 1000², one thread, 60 steps, median of 5 repeats.
A=$1; B=$2; R=${3:-3}; shift 3 2>/dev/null; X="$*"
T=$(mktemp -d)
for r in $(seq "$R"); do
  for pl in "0 1" "1 0"; do
    set -- $pl
    taskset -c "$1" "$A" bench --material nh --threads 1 --nx 1000 --ny 1000 --steps 60 --repeats 5 --no-stream $X 2>/dev/null | grep -o '"mcells_per_s":[0-9.]*' | cut -d: -f2 > "$T/a" &
    taskset -c "$2" "$B" bench --material nh --threads 1 --nx 1000 --ny 1000 --steps 60 --repeats 5 --no-stream $X 2>/dev/null | grep -o '"mcells_per_s":[0-9.]*' | cut -d: -f2 > "$T/b" &
    wait
    a=$(cat "$T/a"); b=$(cat "$T/b")
    echo "round $r, A on core $1, B on core $2: A $a B $b ratio $(awk -v a="$a" -v b="$b" 'BEGIN {printf "%.3f", b / a}')"
  done
done
rm -rf "$T"
