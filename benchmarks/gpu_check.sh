#!/usr/bin/env bash
# The prepared GPU check, as one command for a machine with CUDA.
#
#   bash benchmarks/gpu_check.sh            # on the GPU machine, from the repository root
#
# It runs from the source tree without installing (PYTHONPATH), with the torch that
# the machine has, and writes its logs to $OUT (default benchmarks/output):
#   gpu_env.log                 nvidia-smi, torch and CUDA versions
#   gpu_tests.log               pytest tests/test_cuda.py (CPU/GPU agreement)
#   throughput_cuda_steps.log   GEMM limit, steps/s and ratio for N in $DIMS
#   throughput_cuda_breakdown.log  the step breakdown for N in $DIMS, 4096 chains
#   throughput_cuda_fit.log     tail-fit time, then full-fit wall time for N in
#                               $FIT_DIMS, float64 and float32
# (each with the runner's environment header, and its .metrics.jsonl beside it)
# Each part has its own time limit (seconds: $T_TESTS, $T_THROUGHPUT, $T_BREAKDOWN,
# $T_FIT), so a slow part cannot take the others' results with it; the defaults fit a
# 10-minute call. The exit status is 1 when any part failed or ran out of time.
# DEVICE=cpu with small DIMS and FIT_DIMS runs the same script as a smoke test here.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-benchmarks/output}
DEVICE=${DEVICE:-cuda}
DIMS=${DIMS:-500 2000 5000}
FIT_DIMS=${FIT_DIMS:-500 2000 5000}
T_TESTS=${T_TESTS:-75}
T_THROUGHPUT=${T_THROUGHPUT:-150}
T_BREAKDOWN=${T_BREAKDOWN:-110}
T_FIT=${T_FIT:-230}
mkdir -p "$OUT"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
{
    date -u
    nvidia-smi 2>&1 || echo "nvidia-smi: not available"
    python -c "import sys, torch, numpy, scipy, sklearn; print(sys.version); \
print('torch', torch.__version__, 'cuda', torch.version.cuda, 'available', \
torch.cuda.is_available()); print('numpy', numpy.__version__, 'scipy', scipy.__version__, \
'scikit-learn', sklearn.__version__)"
} 2>&1 | tee "$OUT/gpu_env.log"
status=0
timeout "$T_TESTS" python -m pytest -q -p no:cacheprovider tests/test_cuda.py 2>&1 \
    | tee "$OUT/gpu_tests.log" || status=1
# one command per part, each writing its own log: a part's failure or time-out sets
# the status here
part() {
    local limit=$1 tag=$2
    shift 2
    timeout "$limit" python -m benchmarks throughput --device "$DEVICE" --out "$OUT" \
        --tag "_cuda_$tag" "$@" 2>&1 || status=1
}
# shellcheck disable=SC2086  # the dimension lists are word lists on purpose
part "$T_THROUGHPUT" steps --dims $DIMS --autograd-dims 500 --parts throughput
# shellcheck disable=SC2086
part "$T_BREAKDOWN" breakdown --dims $DIMS --chains 4096 --parts breakdown
# shellcheck disable=SC2086
part "$T_FIT" fit --fit-dims $FIT_DIMS --fit-dtypes float64 float32 --parts tail fit
exit $status
