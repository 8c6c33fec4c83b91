#!/usr/bin/env bash
# The benchmark pass recorded in docs/benchmarks.md: every figure there comes from one of these
# commands. Run on an otherwise idle machine; results go to benches/results/<UTC stamp>/.
# Usage: benches/run_all.sh [SECONDS_PER_BENCH]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
secs=${1:-10}
scripts/ensure-libtorch.sh
cargo build --release --locked --bin promptpick
bin=target/release/promptpick
out="benches/results/$(date -u +%Y%m%d-%H%M%S)"
mkdir -p "$out"
# The CPU family and its bf16/AMX flags decide the bf16 rows (docs/benchmarks.md: emulated without avx512_bf16).
{ uname -a; lscpu | grep -E 'Model name|^CPU\(s\)|CPU family|^Model:'
  echo "bf16 flags: $(grep -m1 flags /proc/cpuinfo | tr ' ' '\n' | grep -E 'avx512_bf16|amx' | tr '\n' ' ')"; uptime
  # A VM's stolen time (the `st` column) makes every figure below meaningless when it is high.
  vmstat 1 3 || echo "vmstat: not installed (Debian procps)"; } > "$out/machine.txt"
run() { local name=$1; shift; echo "== $name: $*" >&2; "$@" 2>"$out/$name.log" | tail -n 1 > "$out/$name.json"; cat "$out/$name.json"; }

# Simulation shard, one core (taskset pins it), teacher observations.
run sim_tabletop5_60hz taskset -c 0 $bin sim bench --scene tabletop --objects 5 --envs 16 --seconds "$secs" --obs teacher --json
run sim_tabletop1_60hz taskset -c 0 $bin sim bench --scene tabletop --objects 1 --envs 16 --seconds "$secs" --obs teacher --json
run sim_tabletop5_student taskset -c 0 $bin sim bench --scene tabletop --objects 5 --envs 16 --seconds "$secs" --obs student --json
# PPO update: ours and the PyTorch peer, same net, batch, precision and threads.
# LSTM: 4096 samples as 128 sequences of 32 steps on both sides (their default --seq-len).
for net in mlp lstm; do
  for p in fp32 bf16; do
    run ppo_${net}_${p} $bin bench ppo-update --net $net --batch 4096 --precision $p --seconds "$secs" --threads 2 --json
    echo "== torch_${net}_${p}" >&2
    .venv/bin/python benches/ppo_update_torch.py --net $net --batch 4096 --precision $p --seconds "$secs" --threads 2 \
      2>"$out/torch_${net}_${p}.log" | tail -n 1 > "$out/torch_${net}_${p}.json"; cat "$out/torch_${net}_${p}.json"
  done
done
# End to end: tabletop-1 on the mini-cluster for 2 minutes; steps/s from metrics.csv.
rm -rf "$out/train"
$bin train --preset tabletop-1 --run-dir "$out/train" --no-progress --set budget.max_wall_seconds=120 2>"$out/train.log" >/dev/null
awk -F, 'NR > 1 { last = $3; wall = $4 } END { printf "{\"env_steps\": %d, \"wall_seconds\": %.1f, \"env_steps_per_s\": %.1f}\n", last, wall, last / wall }' \
  "$out/train/metrics.csv" | tee "$out/train_end_to_end.json"
{ vmstat 1 3 || echo "vmstat: not installed"; } > "$out/vmstat_end.txt"
echo "results in $out" >&2
