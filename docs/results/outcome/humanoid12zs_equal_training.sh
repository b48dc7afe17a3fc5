#!/bin/bash
# Table 5's zero-shot rows at equal training: the zero-shot loop's best reward (no CAPS, as the loop
# trained it) and R_ref (the generic flat-foot reward), 1000 iterations each with the loop's R_ref
# policy as teacher, seeds 1-3, one thread each, two streams side by side.
export RUST_BACKTRACE=0
B=/work/bin/anybipe-s7
cd /work/runs/h12zseq
T=/work/runs/h12zs/tasks/humanoid12zs_flat.toml
one() { # reward label seed
  $B train --task $T --reward $1 --reference onnx:teacher.onnx --iterations 1000 --threads 1 --seed $3 --out ${2}_s$3 > ${2}_s$3.log 2>&1
  $B eval ${2}_s$3/policy.onnx --task $T --reward $1 --out ${2}_s$3/eval > ${2}_s$3.eval.log 2>&1
}
(one best_reward.rs best 1; one best_reward.rs best 2; one best_reward.rs best 3) &
(one reference ref 1; one reference ref 2; one reference ref 3) &
wait
echo "all done $(date)"
