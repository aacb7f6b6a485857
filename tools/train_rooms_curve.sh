#!/usr/bin/env bash
# Test Success / SPL of the baseline against the number of generated training rooms at an
# equal frame budget (docs/generated-rooms.md): the feature cache of the largest set (the
# smaller sets are its first rooms), one baseline per set, two at a time on one thread
# each, then every run on the val and the test episodes over 3 seeds with a plot.
#
#   tools/train_rooms_curve.sh [FRAMES=500000] [OUT=runs/rooms] [ROOMS="80 320 1000"]
set -euo pipefail
frames=${1:-500000}
out=${2:-runs/rooms}
rooms=${3:-80 320 1000}
navmem=${NAVMEM:-navmem}
mkdir -p "$out"
largest=$(printf '%s\n' $rooms | sort -n | tail -n 1)
"$navmem" --train-rooms "$largest" features --split train --json > "$out/features.json"
train() {
  RAYON_NUM_THREADS=1 "$navmem" --train-rooms "$1" train baseline --frames "$frames" \
    --out "$out/gen$1" --json > "$out/gen$1.json"
}
set -- $rooms
while [ $# -gt 0 ]; do
  train "$1" & a=$!
  if [ $# -gt 1 ]; then train "$2" & b=$!; wait "$b"; shift; fi
  wait "$a"; shift
done
runs=$(for n in $rooms; do printf '%s ' "$out/gen$n"; done)
"$navmem" eval-rooms $runs --split val --seeds 3 --json > "$out/val.json"
"$navmem" eval-rooms $runs --split test --seeds 3 --plot "$out/rooms.png" --json > "$out/test.json"
"$navmem" eval-rooms $runs --split test --seeds 3
