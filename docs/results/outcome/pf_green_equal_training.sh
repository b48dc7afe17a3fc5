#!/bin/bash
# Table 5 rows for the point-foot robot: the main job's (main6) best reward and R_ref, 1000
# iterations each with main6's green R_ref policy as teacher, seeds 1-3, one thread each; it waits
# for the humanoid12 zero-shot rows (two streams) to finish first.
cd /work/runs/t5pf
B=/work/bin/anybipe-s7
export RUST_BACKTRACE=0
while pgrep -f "h12zseq" > /dev/null || pgrep -f "humanoid12zs_flat.toml" > /dev/null; do sleep 20; done
echo "start $(date)"
one() { # reward label seed
  $B train --task pf_envs128.toml --reward $1 --reference onnx:teacher.onnx --iterations 1000 --threads 1 --seed $3 --out ${2}_s$3 > ${2}_s$3.log 2>&1
  $B eval ${2}_s$3/policy.onnx --task pf_envs128.toml --reward $1 --out ${2}_s$3/eval > ${2}_s$3.eval.log 2>&1
}
(one best_reward.rs best 1; one best_reward.rs best 2; one best_reward.rs best 3) &
(one reference ref 1; one reference ref 2; one reference ref 3) &
wait
echo "all done $(date)"
