"""Dev-set (seed 500) traces of held-then-dropped episodes under a mixer: when the operator had authority,
and what the object did relative to the palm before it was lost."""
import sys
import numpy as np
from lerobot_telecatch.daim import eval_teleop as et
from lerobot_telecatch.core import episode
from lerobot_telecatch.core.daim_config import parse_mixer_spec
from lerobot_telecatch.core.keys import OBJECT_RELATIVE
from lerobot_telecatch.daim.denoise_hook import attach_daim
from lerobot_telecatch.policies.runtime import load_policy

op, policy, trials, spec = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
cfg = et.EvalTeleopConfig(seed=500, operator=op, intent="lift", trials=trials, policies={"P": policy})
lp = load_policy(policy, "cpu", 1, name="P", field="policies.P")
handle = attach_daim(lp.policy, parse_mixer_spec(spec), preprocessor=lp.preprocessor)
for oi, obj in enumerate(et.resolve_objects(cfg.objects)):
    env = et.make_env(cfg, obj, drives=False, point_cloud=lp.needs_point_cloud, object_state=lp.object_state)
    for k in range(trials):
        seed = et.episode_seed(cfg, oi, k)
        act, on_reset = et.driver(env, seed, lp)
        rows = []
        def on_step(obs, action, reward, terminated, truncated, info):
            rel = np.asarray(obs[OBJECT_RELATIVE], float).reshape(-1)
            w = (handle.authority or [0.0])[0]
            rows.append((bool(info.get("holding")), w, rel[0], float(np.linalg.norm(rel[1:4]))))
        ep = episode.run_episode(env, seed, act, on_reset=on_reset, on_step=on_step)
        held = [i for i, r in enumerate(rows) if r[0]]
        if held and not ep.success:
            first, last = held[0], held[-1]
            wmax_step = int(np.argmax([r[1] for r in rows]))
            seq = " ".join(f"{i}:{r[1]:.2f}/{100*r[2]:.0f}cm/{r[3]:.2f}" for i, r in enumerate(rows) if first - 2 <= i <= last + 3)
            print(f"{obj} seed {seed}: first hold {first}, last hold {last}, max w {max(r[1] for r in rows):.2f} at {wmax_step}\n   {seq}", flush=True)
    env.close()
