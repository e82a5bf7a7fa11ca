#!/usr/bin/env bash
# Copy what one `bash bench/gpu_run.sh bench TASK` command wrote under $OUT into bench/: the tables
# bench/train_gpu_<TASK>[_scaling].md/.json with the card they ran on, bench/sim_gpu_<TASK>_<N>.md and
# bench/profile_gpu_<TASK>.md. (The queue's training runs come back as archives that
# `python bench/gpu_queue.py unpack DIR` puts into results/.)
#
#   bash bench/gpu_unpack.sh DIR TASK      # DIR: the folder holding what came back from $OUT
set -eu
src=$1 task=$2
cd "$(dirname "$0")/.."
for name in "train_gpu_$task" "train_gpu_${task}_scaling"; do
  [ -f "$src/bench/$name.md" ] && cp "$src/bench/card.txt" "bench/${name}_card.txt"
done
for f in "$src"/bench/train_gpu_"$task"{,_scaling}.{md,json} "$src"/bench/sim_gpu_"$task"_*.md \
         "$src"/bench/profile_gpu_"$task".md; do
  [ -f "$f" ] && cp "$f" bench/
done
git status --short bench
