#!/bin/bash
# Loop run loop_h12x, iteration 2's best (offline03: CAPS 0.1, its teacher iteration 1's yellow
# best, seed 1, 1000 iterations; SA yellow at 2.8 %) trained again with the teacher term decaying
# to zero over the training. Everything else as the loop ran it.
B=/work/bin/anybipe-s7; cd /work/runs/h12decay
$B train --task task_decay.toml --reward reward.rs --reference onnx:teacher.onnx --iterations 1000 --threads 1 --seed 1 --smoothness 0.1 --out decay > decay.log 2>&1
$B eval decay/policy.onnx --task task_decay.toml --reward reward.rs --out decay/eval > decay.eval.log 2>&1
echo "done $(date)"
