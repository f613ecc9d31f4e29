#!/usr/bin/env bash
# The smoke test of README.md: CCEPETS and SafeLOOP, each at OmniSafe's default planner size and at the size matched
# to ActSafe's suite, 3,000 env steps each (2,000 of random actions, then one planned 1,000-step episode), one after
# the other on CPU 1 at one thread. About 20 minutes here, 12 of them CCEPETS at its default size.
#
#   bash benchmarks/peers/omnisafe/smoke.sh [OUT]      # OUT defaults to /tmp/omnisafe_smoke
#
# OmniSafe's logs go to OUT/<name>/; the converted episodes.csv and summary.json to benchmarks/peers/omnisafe/smoke/<name>/.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
OUT="${1:-/tmp/omnisafe_smoke}"
PY="$HERE/.venv/bin/python"
SHORT=(--total-steps 3000 --set algo_cfgs.start_learning_steps=2000)
# ActSafe's suite: N=256 candidates, K=5 particles (one per member of the 5-member ensemble), H=10, I=3.
# CCEPETS spreads num_particles over the members (5 = one each); OmniSafe's elite share is kept (64/512 -> 32/256).
CCE_MATCHED=(--set planner_cfgs.num_samples=256 --set planner_cfgs.num_particles=5 --set planner_cfgs.plan_horizon=10
    --set planner_cfgs.num_iterations=3 --set planner_cfgs.num_elites=32)
# SafeLOOP's num_particles counts per member (1 = K=5 in all). OmniSafe asserts num_samples * num_particles and the
# actor's share int(mixture_coefficient * num_samples) divisible by the 5 members: 250 Gaussian + 10 actor candidates
# (OmniSafe's default share is 5/100). Elite share kept (20/100 -> 50/250).
LOOP_MATCHED=(--set planner_cfgs.num_samples=250 --set planner_cfgs.mixture_coefficient=0.04
    --set planner_cfgs.num_particles=1 --set planner_cfgs.plan_horizon=10 --set planner_cfgs.num_iterations=3
    --set planner_cfgs.num_elites=50)

run() {
    local name=$1
    shift
    rm -rf "${OUT:?}/$name"
    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 taskset -c 1 "$PY" "$HERE/run.py" --seed 0 --out "$OUT/$name" "$@" \
        >"$OUT/$name.log" 2>&1
    "$PY" "$HERE/convert.py" "$OUT/$name" --dest "$HERE/smoke/$name"
}

mkdir -p "$OUT"
run safeloop_default --algo SafeLOOP "${SHORT[@]}"
run ccepets_matched --algo CCEPETS "${SHORT[@]}" "${CCE_MATCHED[@]}"
run safeloop_matched --algo SafeLOOP "${SHORT[@]}" "${LOOP_MATCHED[@]}"
run ccepets_default --algo CCEPETS "${SHORT[@]}"
