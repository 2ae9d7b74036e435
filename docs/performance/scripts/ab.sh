#!/bin/bash
# ab.sh OLD NEW: the two binaries alternating — four rounds of NH 1000² on 1 and 2 threads (the
# STREAM triad in rounds 1 and 3), then three rounds of the time-to-solution box (401², 2 threads).
# One JSON line per measurement, each after a "## binary round" header.
O=$1; N=$2
for r in 1 2 3 4; do
  s="--no-stream"; [ "$r" = 1 ] || [ "$r" = 3 ] && s=""
  for B in "$O" "$N"; do echo "## $B r$r"; "$B" bench --material nh --threads 1 --threads 2 --nx 1000 --ny 1000 --steps 40 --repeats 3 $s 2>/dev/null; done
done
for r in 1 2 3; do for B in "$O" "$N"; do echo "## 401 $B r$r"; "$B" bench --material nh --threads 2 --nx 401 --ny 401 --steps 50 --repeats 3 --no-stream 2>/dev/null; done; done
