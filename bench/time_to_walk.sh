#!/usr/bin/env bash
# Time to a walking policy: trains a task from scratch once per seed until its policy walks in
# the default sim-to-sim twin (`anybipe train --until-walks`: a checkpoint every --check-every
# iterations runs in the twin; walking is no fall and at least 0.7 of the commanded forward speed)
# or, with --threshold, until E_train per episode (rolling mean over 100 episodes) reaches it. It
# prints the wall time (training: collection + learning), iterations, env steps and E_train of
# each seed and their medians.
#
#   bench/time_to_walk.sh [--task tasks/pointfoot_flat.toml] [--threshold E | --check-every 100]
#                         [--seeds "1 2 3"] [--threads 2] [--iterations 20000] [--out /tmp/ttw]
#                         [-- extra train args]
#
# Seeds run one after the other (each with --threads); a seed that does not reach the threshold
# within --iterations is reported as such. Iterations and env steps do not depend on the machine
# (a run is a pure function of task, reward and seed); the wall time does: run it on a quiet machine
# and name the CPU. The anybipe binary is target/release/anybipe (built if missing).
set -euo pipefail
cd "$(dirname "$0")/.."
task=tasks/pointfoot_flat.toml threshold= every=100 seeds="1 2 3" threads=2 iterations=20000 out=/tmp/ttw
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --task) task=$2; shift 2 ;;
    --threshold) threshold=$2; shift 2 ;;
    --check-every) every=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --iterations) iterations=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    *) echo "unknown argument $1 (see the header of $0)" >&2; exit 64 ;;
  esac
done
bin=target/release/anybipe
[ -x "$bin" ] || cargo build --release -p anybipe
if [ -n "$threshold" ]; then
  goal="E_train $threshold"; until=(--until-success "$threshold"); marker="^time to E_train"
else
  goal="walking in the twin (checked every $every iterations)"; until=(--until-walks --walk-check-every "$every"); marker="^time to walk"
fi
echo "time to $goal on $task, seeds $seeds, $threads threads; CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
results=()
for seed in $seeds; do
  dir="$out/seed$seed"
  rm -rf "$dir"
  log="$out/seed$seed.log"
  mkdir -p "$out"
  "$bin" train --task "$task" --seed "$seed" --threads "$threads" --iterations "$iterations" \
    "${until[@]}" --out "$dir" "${extra[@]}" > "$log" 2>&1 || { echo "seed $seed: train failed (see $log)"; continue; }
  line=$(grep -m1 "$marker" "$log" || true)
  final=$(grep -m1 '^final:' "$log" || true)
  e_train=$(sed -E 's/.*E_train \/ episode\) ([0-9.]+).*/\1/' <<<"$final")
  if [ -z "$line" ]; then
    echo "seed $seed: not reached within $iterations iterations ($final)"
    continue
  fi
  secs=$(sed -E 's/.*: ([0-9.]+) s of training.*/\1/' <<<"$line")
  its=$(sed -E 's/.*iteration ([0-9]+),.*/\1/' <<<"$line")
  steps=$(sed -E 's/.* ([0-9]+) env steps.*/\1/' <<<"$line")
  echo "seed $seed: $secs s, $its iterations, $steps env steps, E_train $e_train${line##*env steps}"
  results+=("$secs $its $steps $e_train")
done
n=${#results[@]}
if [ "$n" -gt 0 ]; then
  median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
  col() { printf '%s\n' "${results[@]}" | cut -d' ' -f"$1" | median; }
  m_s=$(col 1) m_i=$(col 2) m_e=$(col 3) m_t=$(col 4)
  echo "median over $n seeds that reached it: $m_s s ($(awk -v s="$m_s" 'BEGIN{printf "%.1f", s/60}') min), $m_i iterations, $m_e env steps, E_train $m_t"
fi
