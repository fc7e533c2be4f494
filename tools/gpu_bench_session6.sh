#!/bin/bash
# The GPU rows issues 15 and 16 still need (docs/performance.md "GPU: not measured this session").
# On the lent machine, after the two staging calls of ../shared/gpu/README.md with a pack built by
#   bash ../shared/gpu/pack.sh pymsis==0.13.0
# run it in (at most) three calls of < 10 minutes, each starting with the same exports:
#   bash tools/gpu_bench_session6.sh warm     # compile the kernel modules for CUDA (no timing)
#   bash tools/gpu_bench_session6.sh drag     # issue 15: gravity-only vs NRLMSIS drag vs aero table at 1e5, 1e6
#   bash tools/gpu_bench_session6.sh burns    # issue 16: a scheduled burn on every object vs none at 1e5, 1e6
set -euo pipefail
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
out=${OUT:-.}
B="python3 -m avid_warp.cli bench"
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$out/gpu.txt"
case "${1:-}" in
  warm)
    $B burns --device cuda:0 --n 64 --span 600 --sample 2
    $B device --device cuda:0 --n 64 --gravity zonal:6 --methods dop853:1e-9 --span 600 --drag msis,aero-msis --sample 2 ;;
  drag)
    $B device --device cuda:0 --n 100000,1000000 --gravity zonal:6 --methods dop853:1e-9 --span 86400 \
      --drag msis,aero-msis --sample 16 | tee "$out/bench_drag.txt" ;;
  burns)
    $B burns --device cuda:0 --n 100000,1000000 --span 86400 | tee "$out/bench_burns.txt" ;;
  *) echo "usage: $0 warm|drag|burns" >&2; exit 2 ;;
esac
