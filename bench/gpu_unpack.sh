#!/usr/bin/env bash
# Unpack what one bench/gpu_run.sh command sent back (the device tool's files_at folder) into the
# working tree: bench/train_gpu_<TASK>[_scaling].md/.json and its card, bench/sim_gpu_<TASK>_<N>.md, results/<TASK>/
# (compare.json names its own card), and the checkpoint
# of a method stopped half-way (git-ignored; carry it with the next command to resume).
#
#   bash bench/gpu_unpack.sh FILES_AT TASK
set -eu
src=$1 task=$2
cd "$(dirname "$0")/.."
# the benchmark's card only with a benchmark: a compare-only command ran on whatever card came
for name in "train_gpu_$task" "train_gpu_${task}_scaling"; do
  [ -f "$src/bench/$name.md" ] && cp "$src/bench/card.txt" "bench/${name}_card.txt"
done
for f in "$src"/bench/train_gpu_"$task"{,_scaling}.{md,json} "$src"/bench/sim_gpu_"$task"_*.md; do
  [ -f "$f" ] && cp "$f" bench/
done
[ -f "$src/results_$task.tar.gz" ] && tar xzf "$src/results_$task.tar.gz"
if ls "$src"/ckpt_"$task".tar.part-* >/dev/null 2>&1; then
  cat "$src"/ckpt_"$task".tar.part-* | tar xf -
  echo "carry with the next command:" $(find "results/$task" -name checkpoint.msgpack)
fi
git status --short bench results
