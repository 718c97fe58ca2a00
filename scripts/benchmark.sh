#!/usr/bin/env bash
# The runs behind docs/benchmark.md: a test set from a seed never used for training, the rules and
# the learned policy on the kinematic lane (500 tasks) and in SAPIEN (200 tasks), the paper's
# ablations, the prompt study, the action-resolution study, the unseen-obstacle trial, and the report.
# Everything goes under $BENCH_OUT (default runs/bench); finished runs are resumed, not redone.
# "paper" runs are the paper's Algorithm 1 (no detours: a blocked segment ends, the next one runs);
# "closed" runs correct toward the drawn path and detour around what blocks a stroke.
# Rules runs first: the learned ones need the network (BENCH_ONLY=rules stops after the rules').
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${VENV:-.venv}/bin
OUT=${BENCH_OUT:-runs/bench}
N=${BENCH_TASKS:-500}
N_SIM=${BENCH_SIM_TASKS:-200}
W=${BENCH_WORKERS:-1}
DATA=$OUT/hs-test
[ -f "$DATA/meta.json" ] || "$BIN/anyuser" dataset generate --out "$DATA" --n "$N" --seed ${BENCH_SEED:-2212} --split test
run() { local name=$1; shift; "$BIN/anyuser" benchmark run --data "$DATA" --workers "$W" --out "$OUT/$name" "$@"; }
K=(--robot kinematic --n "$N")
run rules-k-paper "${K[@]}" --policy rules --mode paper
run rules-k-closed "${K[@]}" --policy rules --mode closed_loop
run rules-k-closed-uoms "${K[@]}" --policy rules --mode closed_loop --perturb obstacles
for a in coarse fine continuous; do  # the action-resolution study (base: the paper-mode runs)
  run "rules-k-paper-$a" "${K[@]}" --policy rules --mode paper --actions "$a"
done
run rules-sapien-closed --n "$N_SIM" --policy rules --mode closed_loop
[ "${BENCH_ONLY:-}" = rules ] && exit 0
run learned-k-paper "${K[@]}" --policy learned --mode paper
run learned-k-closed "${K[@]}" --policy learned --mode closed_loop
for a in perception language image sketch; do
  run "learned-k-closed-no-$a" "${K[@]}" --policy learned --mode closed_loop --ablate "$a"
done
run learned-k-closed-one-shot "${K[@]}" --policy learned --mode closed_loop --prompt one
run learned-k-closed-uoms "${K[@]}" --policy learned --mode closed_loop --perturb obstacles
for a in coarse fine continuous; do
  run "learned-k-paper-$a" "${K[@]}" --policy learned --mode paper --actions "$a"
done
run learned-sapien-closed --n "$N_SIM" --policy learned --mode closed_loop
"$BIN/anyuser" benchmark report "$OUT"/rules-k-paper "$OUT"/rules-k-closed "$OUT"/learned-k-paper \
  "$OUT"/learned-k-closed "$OUT"/learned-k-closed-no-* "$OUT"/learned-k-closed-one-shot "$OUT"/*-uoms "$OUT"/*-k-paper-{coarse,fine,continuous} \
  "$OUT"/rules-sapien-closed "$OUT"/learned-sapien-closed --data "$DATA" --out "$OUT/report"
