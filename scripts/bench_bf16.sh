#!/usr/bin/env bash
# Paired rounds of the paper's step (2 threads): talus in float32 and in bfloat16 (whichever
# tier this CPU runs), PyTorch's autograd and torch.compile jets in float32 and under
# bfloat16 autocast, seconds apart, so the ratios within a round compare like with like.
# `scripts/bench_bf16.sh [rounds]`; the peers' venv as ../shared/bench/README.md sets it up.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
T=target/release/talus
SPEC=specs/savage_hutter_curved.pinn
PAPER=(--set pde.count=12000 --set ic.count=4000 --set wall.count=500)
PY=~/.cache/talus-peers/venv-torch/bin/python
lscpu | grep -E "Model name|CPU family|Model:" | tr -s ' '
step() { grep -E "step \(median\)" | awk '{print $3" ms"}'; }
peer() { grep -oE '"median_s": [0-9.]+' | awk '{printf "%.1f ms\n", $2 * 1000}'; }
for r in $(seq 1 "$rounds"); do
    echo "round $r $(date -u +%H:%M:%S)"
    echo "  talus f32        $($T bench $SPEC --terms pde,ic,wall --steps 20 --threads 2 "${PAPER[@]}" | step)"
    echo "  talus bf16       $($T bench $SPEC --terms pde,ic,wall --steps 20 --threads 2 "${PAPER[@]}" --precision bf16 | step)"
    for v in autograd compile_jet; do
        for a in off bf16; do
            out=$(cd ../shared/bench && $PY bench_torch.py --variant $v --config full --steps 20 --autocast $a 2>/dev/null | tail -1)
            echo "  torch $v $a   $(echo "$out" | peer)"
        done
    done
done
