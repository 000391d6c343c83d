"""Dev-set diagnosis (seed 500): per-dimension hold distance and success per mixer variant."""
import json, sys
import numpy as np
from lerobot_telecatch.daim import eval_teleop as et
from lerobot_telecatch.daim.agency import phase_masks
from lerobot_telecatch.core import episode
from lerobot_telecatch.core.daim_config import parse_mixer_spec
from lerobot_telecatch.daim.denoise_hook import attach_daim
from lerobot_telecatch.policies.runtime import load_policy

import os
from lerobot_telecatch.daim import denoise_hook as dh
from lerobot_telecatch.daim.schedule import dynamics_gains
_orig_build = dh.DAIMHandle.build_context
def _build(self, batch):
    ctx = _orig_build(self, batch)
    split = os.environ.get("SPLIT")
    if ctx is None or self.cfg.mixer != "guarded" or not split:
        return ctx
    rows = dh._rows(batch[dh.OBJECT_DYNAMICS_KEY], len(ctx.valid))
    daim = [dynamics_gains(r, self.cfg)[1] for r in rows]
    if split == "arm":      # operator earns the arm only
        ctx.a_arm, ctx.a_max = ctx.a_max, daim
    else:                   # operator earns the fingers only
        ctx.a_arm = daim
    return ctx
dh.DAIMHandle.build_context = _build
op, policy, trials, specs = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
cfg = et.EvalTeleopConfig(hand="shadow" if "shadow" in policy else "linker16", seed=500, operator=op, intent="lift",
                          trials=trials, policies={"P": policy})
lp = load_policy(policy, "cpu", 1, name="P", field="policies.P")
_, normalize = et.agency_space({"P": lp})
objects = et.resolve_objects(cfg.objects)
for spec in specs:
    attach_daim(lp.policy, parse_mixer_spec(spec), preprocessor=lp.preprocessor)
    succ, arm, fing, tot, drop_after_hold, perdim = [], [], [], [], 0, []
    for oi, obj in enumerate(objects):
        env = et.make_env(cfg, obj, drives=False, point_cloud=lp.needs_point_cloud, object_state=lp.object_state)
        for k in range(trials):
            seed = et.episode_seed(cfg, oi, k)
            act, on_reset = et.driver(env, seed, lp)
            tr = et.StepTrace(lp)
            ep = episode.run_episode(env, seed, act, on_reset=on_reset, on_step=tr)
            _, hold = phase_masks(tr.contact, tr.holding)
            d = normalize(np.array(tr.executed)) - normalize(np.array(tr.reference))
            succ.append(ep.success)
            if hold.any():
                arm.append(np.linalg.norm(d[hold, :6], axis=1).mean()); fing.append(np.linalg.norm(d[hold, 6:], axis=1).mean())
                tot.append(np.linalg.norm(d[hold], axis=1).mean()); perdim.append((d[hold] ** 2).mean(0))
                drop_after_hold += int(not ep.success)
        env.close()
    print(json.dumps({"spec": spec, "op": op, "success": float(np.mean(succ)), "n": len(succ), "hold_eps": len(tot),
                      "dropped_after_hold": drop_after_hold, "hold_total": float(np.mean(tot)),
                      "hold_arm": float(np.mean(arm)), "hold_fingers": float(np.mean(fing)), "msq_per_dim": [round(float(x), 2) for x in np.mean(perdim, 0)]}), flush=True)
