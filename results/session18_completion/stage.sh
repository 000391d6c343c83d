#!/bin/bash
# copy the finished eval-teleop runs into results/session18_completion/evals/<part>/ (slim episodes): the tracked
# seed-1001 / 1002 rows, the Tele-Catch rows, the linker16 privileged and none rows (the none part takes session
# 17's linker16 passive / Tele-Pure rows, which read no policy setting, as its base rows, as session 17 did for
# ShadowHand)
R=/work/main/results/session18_completion/evals; S=/work/s18/staged
rm -rf $S; mkdir -p $S/tracked $S/telecatch $S/l16_privileged $S/l16_none
for d in /work/s18/evals/*/; do n=$(basename $d); [ -f $d/results.json ] || continue
  case $n in tc_*) ln -s $d $S/telecatch/${n#tc_};; t_*) ln -s $d $S/tracked/${n#t_};; l16p_*) ln -s $d $S/l16_privileged/${n#l16p_};; l16n_*) ln -s $d $S/l16_none/${n#l16n_};; esac; done
if ls $S/l16_none/* > /dev/null 2>&1; then for o in train unseen; do ln -s /work/s17/evals/l16p_base_$o $S/l16_none/base_$o; done; fi
for s in tracked telecatch l16_privileged l16_none; do /work/main/.venv/bin/python /work/main/results/session9_agency/copy_evals.py $S/$s $R/$s > /dev/null; done
