#!/bin/bash
# Point-foot time to walk with the DoF-limit term charged only past the hard limit (-100 per rad),
# seeds 3, 2, 1, one thread each, the sixth session's command otherwise. A reward file runs
# (The task copy saves every 50 iterations, so the checkpoints at multiples of 250 exist.)
# sandboxed, so `--until-walks` is refused: this script does its checks from outside, every 250
# iterations (`anybipe export` + `anybipe eval`), and stops the training at the first walker.
export RUST_BACKTRACE=0
B=/work/bin/anybipe-s7
cd /work/runs/pfhard
for S in 3 2 1; do
  O=hard_s$S; mkdir -p $O.checks
  $B train --task pf_envs128.toml --reward pointfoot_hard.rs --threads 1 --seed $S --iterations 5000 --out $O > $O.log 2>&1 &
  P=$!
  for IT in $(seq 250 250 5000); do
    while [ ! -f $O/model_$((IT+50)).ckpt ] && kill -0 $P 2>/dev/null; do sleep 10; done
    [ -f $O/model_$IT.ckpt ] || break
    $B export $O/model_$IT.ckpt --out $O.checks/policy_$IT.onnx > /dev/null 2>&1
    $B eval $O.checks/policy_$IT.onnx --task pf_envs128.toml --reward reference --out $O.checks/eval_$IT > $O.checks/eval_$IT.log 2>&1
    V=$(grep "tracked forward velocity" $O.checks/eval_$IT.log | sed 's/.*| \([-0-9.]*\) (\([0-9.]*\)).*/\1 \2/')
    T=$(grep "survival (s)" $O.checks/eval_$IT.log | sed 's/.*| \([0-9.]*\) (.*/\1/')
    SA=$(grep "^verdict:" $O.checks/eval_$IT.log | awk '{print $2}')
    W=$(python3 -c "v,c='$V'.split(); print('walks' if float(v)>=0.7*float(c) and float('$T')>=40.0 else 'no')")
    echo "seed $S iteration $IT: tracks $V, survives $T s, SA $SA: $W" | tee -a checks.txt
    if [ "$W" = walks ]; then kill $P; break; fi
  done
  wait $P
done
echo "all done $(date)"
