"""Dev diagnostic (session 9, dev seeds only): per-step trace of a mixer on a few throws."""
import json, sys, time
import numpy as np
from lerobot_telecatch.core import episode
from lerobot_telecatch.core.daim_config import parse_mixer_spec
from lerobot_telecatch.core.keys import TELEOP_ACTION, OBJECT_RELATIVE
from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, make_env, episode_seed, agency_space, resolve_objects
from lerobot_telecatch.daim.denoise_hook import attach_daim
from lerobot_telecatch.policies.runtime import load_policy, policy_step, start_episode

op, mixers, trials, out = sys.argv[1], sys.argv[2].split(";"), int(sys.argv[3]), sys.argv[4]
seed = int(sys.argv[5]) if len(sys.argv) > 5 else 500
cfg = EvalTeleopConfig(hand="shadow", objects=["train"], trials=trials, seed=seed, operator=op, intent="lift",
                       policies={"DP-U3R": "dp_u3r_shadow"}, n_action_steps=1)
lp = load_policy("dp_u3r_shadow", "cpu", 1, name="DP-U3R", field="policies.DP-U3R")
space, normalize = agency_space({"DP-U3R": lp})
objects = resolve_objects(cfg.objects)
rows = []
for spec in mixers:
    drives = spec == "telepure"
    if spec.startswith("ext"):
        attach_daim(lp.policy, parse_mixer_spec("none"), preprocessor=lp.preprocessor)
    elif not drives:
        attach_daim(lp.policy, parse_mixer_spec(spec), preprocessor=lp.preprocessor)
    t0 = time.time()
    for oi, obj in enumerate(objects):
        env = make_env(cfg, obj, drives=drives, point_cloud=not drives)
        for k in range(trials):
            s = episode_seed(cfg, oi, k)
            tr = {"ex": [], "ref": [], "hold": [], "rel": [], "contact": [], "alpha": []}
            def on_step(obs, action, reward, term, trunc, info):
                ref = np.asarray(obs[TELEOP_ACTION], float)
                tr["ex"].append(ref if info.get("teleop_drove") else np.clip(np.asarray(action, float), -1, 1))
                tr["ref"].append(ref); tr["hold"].append(bool(info.get("holding"))); tr["contact"].append(bool(info.get("in_contact")))
                tr["rel"].append(np.asarray(obs[OBJECT_RELATIVE], float).tolist())
                h = getattr(lp.policy, "_daim_handle", None)
                tr["alpha"].append(None if drives or h is None or h.last_alpha is None else float(h.last_alpha[0]))
            if drives:
                act, on_reset = (lambda o, st: np.zeros(env.unwrapped.n_actions)), None
            elif spec.startswith("ext"):  # ext:<ramp_steps>:<dims arm|all>: post-hoc blend after secure
                kind, ramp, dims = spec.split(":")
                st8 = {"t": None}
                def act(o, stp, ramp=int(ramp), dims=dims, st8=st8):
                    a = policy_step(lp, o)
                    rel = np.asarray(o[OBJECT_RELATIVE], float)
                    sec = bool(rel[0] < 0.10 and np.linalg.norm(rel[1:4]) < 0.3)
                    if kind == "extr":  # reactive: up over ramp steps while secure, down over int(dims) steps otherwise
                        st8["w"] = float(np.clip(st8.get("w", 0.0) + (1.0 / ramp if sec else -1.0 / int(dims)), 0, 1))
                        ref = np.asarray(o[TELEOP_ACTION], float)
                        return a + st8["w"] * (ref - a)
                    if st8["t"] is None and sec:
                        st8["t"] = stp
                    if st8["t"] is not None:
                        w = min(1.0, (stp - st8["t"] + 1) / ramp)
                        ref = np.asarray(o[TELEOP_ACTION], float)
                        if kind == "extc":  # arm follows, fingers within +-margin of the policy (env space)
                            m = float(dims)
                            tgt = ref.copy(); tgt[6:] = np.clip(ref[6:], a[6:] - m, a[6:] + m)
                            a = a + w * (tgt - a)
                        else:
                            n = 6 if dims == "arm" else len(a)
                            a = a.copy(); a[:n] = a[:n] + w * (ref[:n] - a[:n])
                    return a
                on_reset = lambda o: start_episode(lp, s)
            else:
                act, on_reset = (lambda o, st: policy_step(lp, o)), (lambda o: start_episode(lp, s))
            ep = episode.run_episode(env, s, act, on_reset=on_reset, on_step=on_step)
            ex, ref = normalize(np.array(tr["ex"])), normalize(np.array(tr["ref"]))
            d = ex - ref
            rows.append({"mixer": spec, "object": obj, "seed": s, "success": bool(ep.success), "dropped": bool(ep.dropped),
                         "hold": tr["hold"], "contact": tr["contact"], "rel": tr["rel"], "alpha": tr["alpha"],
                         "d_arm": np.linalg.norm(d[:, :6], axis=1).round(3).tolist(),
                         "d_hand": np.linalg.norm(d[:, 6:], axis=1).round(3).tolist(),
                         "ex": ex.round(3).tolist(), "ref": ref.round(3).tolist()})
        env.close()
    sub = [r for r in rows if r["mixer"] == spec]
    print(spec, "success", sum(r["success"] for r in sub), "/", len(sub), "dropped", sum(r["dropped"] for r in sub),
          f"{time.time()-t0:.0f}s", flush=True)
json.dump(rows, open(out, "w"))
