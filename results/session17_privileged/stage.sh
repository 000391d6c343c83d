#!/bin/bash
# copy the finished eval-teleop runs into results/session17_privileged/evals/<setting>/ (slim episodes)
R=/work/main/results/session17_privileged/evals; S=/work/s17/staged
rm -rf $S; mkdir -p $S/privileged $S/none $S/tracked $S/l16_privileged
for d in /work/s17/evals/*/; do n=$(basename $d); [ -f $d/results.json ] || continue
  case $n in base_*) ln -s $d $S/privileged/$n; ln -s $d $S/none/$n;; p_*) ln -s $d $S/privileged/${n#p_};; n_*) ln -s $d $S/none/${n#n_};; t_*) ln -s $d $S/tracked/${n#t_};; l16p_*) ln -s $d $S/l16_privileged/${n#l16p_};; esac; done
for s in privileged none tracked l16_privileged; do /work/main/.venv/bin/python /work/main/results/session9_agency/copy_evals.py $S/$s $R/$s > /dev/null; done
