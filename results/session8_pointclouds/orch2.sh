#!/bin/bash
# evaluations, each as soon as its checkpoints exist (issue 14, session 8 protocol)
cd /work/s8
wait_for() { while pgrep -f "output_dir=/work/s8/$1 " > /dev/null || [ ! -d /work/s8/$1/checkpoints/last/pretrained_model ]; do sleep 30; done; }
wait_for priv_dp3; wait_for priv_dp
echo "$(date) C starts"
./eval.sh privileged_train_C train "{DP: /work/s8/priv_dp/checkpoints/last/pretrained_model, DP3: /work/s8/priv_dp3/checkpoints/last/pretrained_model}" "[]" false > evals/C.log 2>&1 &
wait_for tr_dp3; wait_for tr_dp
echo "$(date) A starts"
./eval.sh tracked_train_A train "{DP: /work/s8/tr_dp/checkpoints/last/pretrained_model, DP3: /work/s8/tr_dp3/checkpoints/last/pretrained_model}" "[daim]" false > evals/A.log 2>&1 &
wait_for tr_dpu3r_chamfer
echo "$(date) B starts"
./eval.sh tracked_train_B train "{DP-U3R: /work/s8/tr_dpu3r_chamfer/checkpoints/last/pretrained_model}" "[daim]" true > evals/B.log 2>&1 &
./eval.sh tracked_unseen_A unseen "{DP: /work/s8/tr_dp/checkpoints/last/pretrained_model, DP3: /work/s8/tr_dp3/checkpoints/last/pretrained_model, DP-U3R: /work/s8/tr_dpu3r_chamfer/checkpoints/last/pretrained_model}" "[]" true > evals/UT.log 2>&1 &
./eval.sh privileged_unseen_A unseen "{DP: /work/s8/priv_dp/checkpoints/last/pretrained_model, DP3: /work/s8/priv_dp3/checkpoints/last/pretrained_model, DP-U3R: dp_u3r_shadow}" "[]" false > evals/UP.log 2>&1 &
wait
echo "$(date) all evaluations done"
