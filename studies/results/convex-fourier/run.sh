#!/bin/bash
# usage: [D=DIR] run.sh SEED NAME...   trains DIR/NAME.pinn (DIR: /tmp/cx unless set), evals,
# appends a line to DIR/results.txt. Session 21 ran it with /tmp/cx, session 22
# (../planar-mass/) with D=/tmp/pl.
T=/work/main/target/release/talus
D=${D:-/tmp/cx}
seed=$1; shift
for n in "$@"; do
  out=$D/runs/$n-s$seed; rm -rf $out
  s0=$(date +%s.%N)
  $T train $D/$n.pinn --out $out --seed $seed --threads ${THREADS:-2} --score-every 1000 $EXTRA > $D/runs/$n-s$seed.log 2>&1
  $T eval $out > $D/runs/$n-s$seed.eval 2>&1
  s1=$(date +%s.%N)
  echo "$n seed=$seed wall=$(echo "$s1-$s0"|bc) $(grep -E '^\s+(track_err|max_l1_h)' $D/runs/$n-s$seed.eval | tr -s ' ' | tr '\n' ' ') $(grep mass_err_max_pct $D/runs/$n-s$seed.eval|tr -s ' ')" >> $D/results.txt
done
