#!/bin/bash
# Issue 30 item 3: the designer's DoF-limit answer at equal training. The hard-limit form's first
# walkers (seeds 2 and 3, iteration 1750) were SA red on a joint limit (time_to_walk.md, eighth
# session). Here the same reward with the designer's answer (dof_pos_limits x3), the same task,
# seeds and cadence; checks every 250 from outside (a reward file is sandboxed), stopping at the
# first walker.
export RUST_BACKTRACE=0
B=/work/bin/anybipe-s9
cd /work/runs/pfhard3
one() {
  S=$1; O=x3_s$S; mkdir -p $O.checks
  $B train --task pf_envs128.toml --reward pointfoot_hard_x3.rs --threads 1 --seed $S --iterations 5000 --out $O > $O.log 2>&1 &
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
}
one 2 & one 3 & wait
echo "all done $(date)" > done
