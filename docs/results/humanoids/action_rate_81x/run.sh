#!/bin/bash
# Issue 30: does the action_rate weight the old designer compounded (81x) cost anything once CAPS 0.2 answers?
# Round 3's best reward of the humanoid12 loop at 81x and at 3x, same teacher, CAPS 0.2, 1000 iterations.
B=/work/bin/anybipe-s9
T=/work/main/tasks/humanoid12_flat.toml
D=/work/runs/h12ar
cd /work/main
for seed in 1 2; do
  for v in ar81 ar3; do
    ( $B train --task $T --reward $D/$v.rs --reference onnx:$D/teacher.onnx --smoothness 0.2 \
        --iterations 1000 --threads 1 --envs 128 --seed $seed --out $D/${v}_s$seed > $D/${v}_s$seed.log 2>&1
      $B eval $D/${v}_s$seed/policy.onnx --task $T --reward reference --training $D/${v}_s$seed --out $D/${v}_s$seed/eval > $D/${v}_s$seed.eval.log 2>&1 ) &
  done
  wait
done
echo finished > $D/done
