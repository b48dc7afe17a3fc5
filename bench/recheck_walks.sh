#!/usr/bin/env bash
# Re-evaluate the walk-check policies of an `anybipe train --until-walks` run in iteration order,
# with the current binary, and stop at the first that walks (>= 0.7 of the commanded forward
# velocity, no fall over the twin's plan). For a run measured with an older walk test.
#
#   bench/recheck_walks.sh TASK RUN_DIR     (BIN=path/to/anybipe to pick a binary)
#
# Prints one line per checkpoint: iteration, tracked (commanded) forward velocity, survival
# (planned), SA verdict; then `FIRST WALKS <iteration>`. Evaluations go to RUN_DIR/recheck/<it>/.
set -euo pipefail
task=$1
dir=$2
bin=${BIN:-target/release/anybipe}
mapfile -t its < <(ls "$dir"/walk_checks/ | sed -n 's/^policy_\([0-9]*\)\.onnx$/\1/p' | sort -n)
[ ${#its[@]} -gt 0 ] || { echo "no walk_checks/policy_<it>.onnx in $dir" >&2; exit 1; }
for n in "${its[@]}"; do
  out=$dir/recheck/$n
  mkdir -p "$out"
  "$bin" eval "$dir/walk_checks/policy_$n.onnx" --task "$task" --reward reference \
    --out "$out/ev" --overwrite >"$out/eval.txt" 2>&1 || { echo "$n: eval failed ($out/eval.txt)"; continue; }
  # Table 2 rows: `| tracked forward velocity (m/s) | 0.72 (1.00) |`, `| survival (s) | 40.00 (40.00) |`.
  fwd=$(grep -m1 '^| tracked forward velocity' "$out/eval.txt" | awk -F'|' '{print $3}')
  surv=$(grep -m1 '^| survival (s)' "$out/eval.txt" | awk -F'|' '{print $3}')
  verdict=$(grep -m1 '^verdict' "$out/eval.txt" | awk '{print $2}')
  echo "$n fwd $fwd surv $surv $verdict"
  if python3 - "$fwd" "$surv" <<'EOF'
import sys
v, c = (float(x.strip("()")) for x in sys.argv[1].split())
s, p = (float(x.strip("()")) for x in sys.argv[2].split())
sys.exit(0 if c > 0 and v >= 0.7 * c and s >= p - 1e-9 else 1)
EOF
  then
    echo "FIRST WALKS $n"
    break
  fi
done
