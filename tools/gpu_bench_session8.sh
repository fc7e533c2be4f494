#!/bin/bash
# The GPU rows of session 8 in one device call of < 10 minutes (staged pack of warp-lang 1.20.1 + pymsis,
# sgp4, pyerfa, pymap3d, dask, distributed, dask-cuda; the kernel cache built from this export):
#   git archive HEAD | tar x -C .gpu8/src                                   # the sources of the cache
#   WARP_CACHE_PATH=$PWD/.gpu8/kc python tools/aot_cuda.py                  # sm_90 modules, no GPU needed
#   device: carry [".gpu8/src", ".gpu8/kc"], command: cd .gpu8/src && bash tools/gpu_bench_session8.sh ../kc [STEPS]
# STEPS (default all): space-separated names of the steps below. Each step has its own time limit,
# writes its log under $OUT and prints its tail; steps.txt has the times.
set -u
cache=$(cd "${1:-../kc}" && pwd)
want=" ${2:-rhs members campaign drag burns screening tests} "
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 WARP_CACHE_PATH=$cache
out=${OUT:-.}
B="python3 -m avid_warp.cli bench"
C="python3 -m avid_warp.cli campaign assets/campaigns/debris_field_gpu.toml --device cuda --no-progress --no-plots"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/gpu.txt"
step() {
  local name=$1 lim=$2; shift 2
  case "$want" in *" $name "*|*" all "*) ;; *) return ;; esac
  local s=$(date +%s)
  timeout "$lim" "$@" > "$out/$name.txt" 2>&1
  echo "$name rc=$? $(( $(date +%s) - s )) s" | tee -a "$out/steps.txt"
  grep -v "CUDA warning\|^   \|Warp 1\.\|Module .* load on device" "$out/$name.txt" | tail -16
}
step cache 20 python3 -c "import warp as wp; wp.init(); import os; print(len(os.listdir(wp.config.kernel_cache_dir)), 'cached modules')"
# the right-hand side inlined again (kernels/inlining.py) against version 1's row (H100: 4.9e8 object-steps/s at 1e6)
step rhs 90 $B device --device cuda:0 --n 1000000 --gravity zonal:6 --methods dop853:1e-9,rk4:10 \
  --span 86400
# issue 19: members per minute of 10,000-object one-orbit members in one process, batched vs one per launch
step members 120 $B members --device cuda:0 --members 64 --objects 10000 --duration 5760 --max-batch 32 --single --prefetch
# issue 19: the campaign (512 members of 10,000 objects, batches of 32) on one GPU, 1, 2 and 4 worker processes
step campaign 240 bash -c "for w in 4 2 1; do s=\$(date +%s%N); $C --workers \$w --out $out/gpu_w\$w.campaign \
  > $out/campaign_w\$w.log 2>&1; rc=\$?; e=\$(date +%s%N); echo \"workers \$w rc=\$rc command wall \$(( (e - s) / 1000000 )) ms\"; \
  tail -3 $out/campaign_w\$w.log; done"
step drag 130 $B device --device cuda:0 --n 100000,1000000 --gravity zonal:6 --methods dop853:1e-9 --span 86400 \
  --drag msis,aero-msis --sample 16
step burns 80 $B burns --device cuda:0 --n 100000,1000000 --span 86400
step screening 120 $B conjunctions --device cuda:0 --n 30000 --days 7 --baseline
step tests 150 python3 -m pytest tests -q -k cuda -p no:cacheprovider -x --deselect tests/test_atmosphere.py
cat "$out/steps.txt"
