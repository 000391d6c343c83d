"""Where the operator's reference lies in the policy's normalised action space (dev throws, seed 500):
per action dimension the fraction of steps outside the policy's [-1, 1] training range and the mean |x|.
A diagnostic for the linker16 rows, run after the headline rows (it changes nothing in them).

    OMP_NUM_THREADS=1 python results/session12_agency/dev/ref_range.py > results/session12_agency/dev/ref_range.txt
    # other operators (names or profile JSON paths) as arguments, e.g. dev/profiles/expert_beta_skill.json
"""
import sys

import numpy as np

from lerobot_telecatch.daim import eval_teleop as et
from lerobot_telecatch.policies.runtime import load_policy

CASES = [("shadow", "dp_u3r_shadow_beta"), ("linker16", "dp_u3r_linker16_beta")]
for hand, policy in CASES:
    lp = load_policy(policy, name="DP-U3R")
    _, normalize = et.agency_space({"DP-U3R": lp})
    for operator in sys.argv[1:] or ("expert", "novice"):
        cfg = et.EvalTeleopConfig(hand=hand, operator=operator, intent="lift", seed=500, trials=2)
        refs, execs = [], []
        for oi, obj in enumerate(et.resolve_objects(["train"])):
            for mode, sink in (("tele_pure", refs), ("policy", execs)):
                env = et.make_env(cfg, obj, drives=mode == "tele_pure", point_cloud=lp.needs_point_cloud)
                for k in range(cfg.trials):
                    trace = et.StepTrace(None)
                    act, on_reset = et.driver(env, et.episode_seed(cfg, oi, k), lp if mode == "policy" else None)
                    et.episode.run_episode(env, et.episode_seed(cfg, oi, k), act, on_reset=on_reset, on_step=trace)
                    sink.append(normalize(np.array(trace.reference if mode == "tele_pure" else trace.executed)))
                env.close()
        ref, exe = np.concatenate(refs), np.concatenate(execs)   # (steps, A)
        out_ref, out_exe = (np.abs(ref) > 1.0).mean(0), (np.abs(exe) > 1.0).mean(0)
        print(f"{hand} {operator}: {len(ref)} operator steps (Tele-Pure), {len(exe)} policy steps (alone); "
              f"steps outside [-1, 1]: operator {100 * (np.abs(ref) > 1).mean():.1f}%, policy {100 * (np.abs(exe) > 1).mean():.1f}% of entries")
        print("  dim  operator_out%  operator_mean|x|  policy_out%  policy_mean|x|")
        for d in np.argsort(-np.abs(ref).mean(0))[:8]:
            print(f"  {d:3d}  {100 * out_ref[d]:12.1f}  {np.abs(ref[:, d]).mean():16.2f}  {100 * out_exe[d]:10.1f}  "
                  f"{np.abs(exe[:, d]).mean():14.2f}")
