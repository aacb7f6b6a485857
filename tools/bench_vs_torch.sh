#!/usr/bin/env bash
# Same-run throughput comparison of navmem's trainers against PyTorch on CPU:
# the exact SAVN network in both, batched T=20 x B=16 unroll and SAVN's per-worker A3C
# mode (batch 1, 30-step unrolls), interleaved so both see the same machine state.
#
#   pip install torch                      # ~3 GB with its CUDA libraries; CPU kernels are used
#   cargo build --release -p navmem-envs --example bench_train
#   tools/bench_vs_torch.sh [ROUNDS=2] > bench.txt
#
# The torch script is ../shared/bench/savn_torch_bench.py (override with TORCH_BENCH=...).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-2}
torch_bench=${TORCH_BENCH:-../shared/bench/savn_torch_bench.py}
bench=target/release/examples/bench_train
[ -x "$bench" ] || cargo build --release -p navmem-envs --example bench_train
python3 -c 'import torch; print("torch", torch.__version__)'
echo "machine: $(nproc) cores, $(date -u +%FT%TZ)"
for r in $(seq 1 "$rounds"); do
  echo "=== round $r"
  for threads in 2 1; do
    echo "--- batched, $threads thread(s): torch"
    python3 "$torch_bench" --threads "$threads" --mode batched --updates 30
    echo "--- batched, $threads thread(s): navmem"
    "$bench" "$threads" 30 20 16 0
  done
  echo "--- a3c (batch 1, T=30), 1 thread: torch"
  python3 "$torch_bench" --threads 1 --mode a3c --updates 30
  echo "--- a3c (batch 1, T=30), 1 worker, 1 thread: navmem"
  "$bench" 1 30 30 1 1
done
