#!/bin/bash
# usage: run.sh SEED NAME...   trains /tmp/cx/NAME.pinn, evals, appends a line to results.txt
T=/work/main/target/release/talus
seed=$1; shift
for n in "$@"; do
  out=/tmp/pl/runs/$n-s$seed; rm -rf $out
  s0=$(date +%s.%N)
  $T train /tmp/pl/$n.pinn --out $out --seed $seed --threads ${THREADS:-2} --score-every 1000 $EXTRA > /tmp/pl/runs/$n-s$seed.log 2>&1
  $T eval $out > /tmp/pl/runs/$n-s$seed.eval 2>&1
  s1=$(date +%s.%N)
  echo "$n seed=$seed wall=$(echo "$s1-$s0"|bc) $(grep -E '^\s+(track_err|max_l1_h)' /tmp/pl/runs/$n-s$seed.eval | tr -s ' ' | tr '\n' ' ') $(grep mass_err_max_pct /tmp/pl/runs/$n-s$seed.eval|tr -s ' ')" >> /tmp/pl/results.txt
done
