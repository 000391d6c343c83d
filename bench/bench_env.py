"""Env throughput against raw MuJoCo physics of the same model, and the depth camera's cost per frame.

1. Ratio: ``TelecatchEnv.step`` (zero actions, episodes reset as they end: reset cost included)
   against raw physics = ``substeps`` x ``mj_step`` per control step with the same ctrl, on the same
   model in the same process. The raw side replays exactly the env's episodes (each episode's
   randomised model parameters and initial state are restored outside the timed region), so both
   sides simulate the same trajectories. Env and raw blocks are interleaved; the ratio is taken per
   block pair and its median reported. Measured with the point cloud off, then on.
2. Cloud: ``DepthCamera.capture`` (cull + cast + resample) timed on frames sampled during real
   episodes of several objects and both hands (zero actions), with rays cast and hits per frame;
   on a subset, the brute-force cast of every ray (hits checked identical), the same camera with the
   hand's mesh geoms (ShadowHand's forearm) included, and the legacy 64 x 48 camera, interleaved.

    python bench/bench_env.py --seconds 60 --json outputs/bench/env.json
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import mujoco
import numpy as np

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_env_telecatch.point_cloud import CameraConfig, DepthCamera
from lerobot_env_telecatch.randomization import apply_episode_params, refresh_derived_constants

from _common import BenchRun, Figure, add_json_option

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
LEGACY_CAMERA = CameraConfig(pos=(0.42, -0.42, 1.02), look_at=(0.0, 0.0, 0.62), fovy_deg=44.0, width=64, height=48,
                             max_depth=2.0, hand_meshes=True)  # the camera before the catch-region framing


def _state(m, d) -> np.ndarray:
    s = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, s, FULL)
    return s


def env_block(env: TelecatchEnv, n_steps: int, action: np.ndarray) -> tuple[float, float, list]:
    """Seconds spent in ``env.step`` + ``env.reset`` over ``n_steps`` steps, of them in ``env.reset``,
    and the episodes run as (model parameters, initial state, length)."""
    pc = time.perf_counter
    episodes, total, in_reset = [], 0.0, 0.0
    params, start, length = env.episode_params, _state(env.model, env.data), 0
    for _ in range(n_steps):
        t0 = pc()
        _, _, terminated, truncated, _ = env.step(action)
        total += pc() - t0
        length += 1
        if terminated or truncated:
            episodes.append((params, start, length))
            t0 = pc()
            env.reset()
            dt = pc() - t0
            total += dt
            in_reset += dt
            params, start, length = env.episode_params, _state(env.model, env.data), 0
    if length:
        episodes.append((params, start, length))
    return total, in_reset, episodes


def raw_block(env: TelecatchEnv, data: mujoco.MjData, episodes: list, ctrl: np.ndarray) -> float:
    """Seconds of raw physics replaying ``episodes`` (set-up of each episode not timed). Each episode
    starts as the env's reset left it: its parameters, the constants MuJoCo derives from them
    (``mj_setConst``: masses, the solver's mean inertia) and a zero warm start (``mj_resetData``;
    the state does not hold it), so the replay is the env's trajectory bit for bit."""
    m, sub, total = env.model, env.cfg.substeps, 0.0
    for params, start, length in episodes:
        apply_episode_params(m, env.nominal, env.idx, params)
        refresh_derived_constants(m, data)  # ``data`` is scratch here: env.data is not touched
        mujoco.mj_resetData(m, data)
        mujoco.mj_setState(m, data, start, FULL)
        data.ctrl[:] = ctrl
        t0 = time.perf_counter()
        for _ in range(length):
            for _ in range(sub):
                mujoco.mj_step(m, data)
        total += time.perf_counter() - t0
    apply_episode_params(m, env.nominal, env.idx, env.episode_params)  # the env's current episode
    refresh_derived_constants(m, data)
    return total


def bench_ratio(hand: str, obj: str, cloud: bool, seconds: float, block_steps: int, env_cls=TelecatchEnv) -> dict:
    env = env_cls(hand=hand, object=obj, point_cloud=cloud)
    env.reset(seed=0)
    action = np.zeros(env.n_actions)
    env.step(action)
    ctrl = env.data.ctrl.copy()  # zero action -> the same ctrl every step
    env.reset(seed=1)
    data = mujoco.MjData(env.model)
    env_block(env, max(block_steps // 4, 1), action)  # warm-up
    rows, t_end = [], time.perf_counter() + seconds
    while time.perf_counter() < t_end or len(rows) < 3:
        t_env, t_reset, episodes = env_block(env, block_steps, action)
        t_raw = raw_block(env, data, episodes, ctrl)
        n = sum(e[2] for e in episodes)
        rows.append((n / t_raw, n / t_env, len(episodes), n / (t_env - t_reset), t_reset / max(len(episodes) - 1, 1)))
    raw, envr, n_ep, env_no_reset, reset_s = np.array(rows).T
    return {"hand": hand, "object": obj, "point_cloud": cloud, "blocks": len(rows), "block_steps": block_steps,
            "raw_steps_per_s": float(np.median(raw)), "env_steps_per_s": float(np.median(envr)),
            "ratio": float(np.median(envr / raw)), "ratio_min": float(np.min(envr / raw)),
            "ratio_max": float(np.max(envr / raw)), "ratio_without_resets": float(np.median(env_no_reset / raw)),
            "reset_ms": float(np.median(reset_s) * 1e3),
            "steps_per_episode": float(block_steps * len(rows) / n_ep.sum())}


def sample_frames(hand: str, obj: str, n_episodes: int, every: int) -> tuple[TelecatchEnv, list]:
    """qpos/qvel snapshots every ``every`` steps of ``n_episodes`` zero-action episodes."""
    env = TelecatchEnv(hand=hand, object=obj, point_cloud=False)
    frames = []
    for ep in range(n_episodes):
        env.reset(seed=100 + ep)
        for t in range(env.cfg.episode_steps):
            _, _, terminated, truncated, _ = env.step(np.zeros(env.n_actions))
            if t % every == 0:
                frames.append((env.data.qpos.copy(), env.data.qvel.copy()))
            if terminated or truncated:
                break
    return env, frames


def bench_cloud(hands, objects, seconds: float, check_every: int = 4, repeats: int = 3) -> dict:
    """Per frame, ``capture`` is timed ``repeats`` times: the first call (single shot) and the fastest
    (the least disturbed by the other processes of a shared machine) are both reported."""
    per_combo, all_ms, all_first, all_cast, all_hits = [], [], [], [], []
    cmp = {"brute_ms": [], "culled_ms": [], "with_hand_meshes_ms": [], "legacy_ms": [], "legacy_hits": [],
           "hand_mesh_hits": [], "hand_mesh_hit_share": []}
    budget = seconds / (len(hands) * len(objects))
    for hand in hands:
        for obj in objects:
            env, frames = sample_frames(hand, obj, n_episodes=4, every=3)
            m, d = env.model, env.data
            cam = DepthCamera(env.idx, env.cfg.n_points, CameraConfig())
            meshes = DepthCamera(env.idx, env.cfg.n_points, replace(CameraConfig(), hand_meshes=True))
            legacy = DepthCamera(env.idx, env.cfg.n_points, LEGACY_CAMERA)
            rng = np.random.default_rng(0)
            ms, first, cast, hits = [], [], [], []
            t_end = time.perf_counter() + budget
            k = 0
            while time.perf_counter() < t_end or k < len(frames):
                qpos, qvel = frames[k % len(frames)]
                d.qpos[:], d.qvel[:] = qpos, qvel
                mujoco.mj_forward(m, d)
                times = []
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    cam.capture(m, d, rng)
                    times.append((time.perf_counter() - t0) * 1e3)
                ms.append(min(times))
                first.append(times[0])
                cast.append(cam.last_n_cast)
                hits.append(cam.last_n_hits)
                if k % check_every == 0 and k < 4 * len(frames):  # interleaved comparisons on a subset
                    t0 = time.perf_counter()
                    pts, gid = cam.cast(m, d)
                    t1 = time.perf_counter()
                    pts_all, gid_all = cam.cast_all(m, d)
                    t2 = time.perf_counter()
                    if not (np.array_equal(pts, pts_all) and np.array_equal(gid, gid_all)):
                        raise AssertionError(f"culled cast differs from brute force ({hand}, {obj}, frame {k})")
                    legacy.cast_all(m, d)
                    t3 = time.perf_counter()
                    cmp["culled_ms"].append((t1 - t0) * 1e3)
                    cmp["brute_ms"].append((t2 - t1) * 1e3)
                    cmp["legacy_ms"].append((t3 - t2) * 1e3)
                    cmp["legacy_hits"].append(legacy.last_n_hits)
                    if meshes.bodyexclude != cam.bodyexclude or hand == "shadow":
                        t4 = time.perf_counter()
                        _, g_mesh = meshes.cast(m, d)
                        cmp["with_hand_meshes_ms"].append((time.perf_counter() - t4) * 1e3)
                        is_mesh = m.geom_type[g_mesh] == mujoco.mjtGeom.mjGEOM_MESH
                        cmp["hand_mesh_hits"].append(int(is_mesh.sum()))
                        cmp["hand_mesh_hit_share"].append(float(is_mesh.mean()) if len(g_mesh) else 0.0)
                k += 1
            per_combo.append({"hand": hand, "object": obj, "frames": len(ms), "ms_median": float(np.median(ms)),
                              "ms_single_shot_median": float(np.median(first)),
                              "rays_cast_median": float(np.median(cast)), "hits_median": float(np.median(hits)),
                              "hits_min": int(np.min(hits)),
                              "frac_frames_ge_1300_hits": float(np.mean(np.array(hits) >= 1300))})
            all_ms += ms
            all_first += first
            all_cast += cast
            all_hits += hits
    cfg = CameraConfig()
    out = {"camera": {"pos": cfg.pos, "look_at": cfg.look_at, "fovy_deg": cfg.fovy_deg, "width": cfg.width,
                      "height": cfg.height, "rays": cfg.width * cfg.height},
           "ms_median": float(np.median(all_ms)), "ms_p90": float(np.percentile(all_ms, 90)),
           "ms_single_shot_median": float(np.median(all_first)),
           "rays_cast_median": float(np.median(all_cast)), "hits_median": float(np.median(all_hits)),
           "frac_frames_ge_1300_hits": float(np.mean(np.array(all_hits) >= 1300)), "per_combo": per_combo}
    for k, v in cmp.items():
        if v:
            out[k + "_median"] = float(np.median(v))
    return out


def figures(results: dict) -> list[Figure]:
    figs = [Figure(f"env_raw_ratio_{r['hand']}_{r['object']}",
                   f"env / raw physics control steps/s, {r['hand']} {r['object']} (cloud off, resets included)",
                   r["ratio"], target=">= 0.7") for r in results["ratio"]]
    figs += [Figure(f"env_raw_ratio_cloud_{r['hand']}_{r['object']}",
                    f"env / raw physics control steps/s, {r['hand']} {r['object']} (cloud on)", r["ratio"])
             for r in results["ratio_cloud"]]
    c = results["cloud"]
    return figs + [
        Figure("env_cloud_ms_median", "depth-camera cloud per frame, 1300 points, one core (median of best of 3)",
               c["ms_median"], "ms", "<= 1.5"),
        Figure("env_cloud_ms_single_shot", "depth-camera cloud per frame, single shot (median)",
               c["ms_single_shot_median"], "ms"),
        Figure("env_cloud_hits_median", "depth-camera hits on hand and object per frame (median)",
               c["hits_median"], "hits", ">= 1300"),
        Figure("env_cloud_frames_ge_1300_hits", "frames with >= 1300 hits", 100 * c["frac_frames_ge_1300_hits"], "%"),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="total time budget (approximate)")
    add_json_option(ap)
    ap.add_argument("--hands", nargs="+", default=["shadow", "linker16"])
    ap.add_argument("--ratio-objects", nargs="+", default=["ball", "teapot"])
    ap.add_argument("--cloud-objects", nargs="+", default=["ball", "cookie", "teapot", "cup", "bottle"])
    ap.add_argument("--block-steps", type=int, default=300)
    args = ap.parse_args()
    n_ratio = len(args.hands) * len(args.ratio_objects)
    t_ratio = 0.6 * args.seconds / (n_ratio * 1.5)  # cloud-off runs get 2/3 of the ratio time
    bench_run = BenchRun()
    results = {"ratio": [], "ratio_cloud": []}
    print(f"{'hand':9s} {'object':8s} {'cloud':5s} {'raw ctrl steps/s':>16s} {'env steps/s':>12s} {'ratio':>6s}  (min-max)"
          f"  ratio w/o resets, reset ms, steps/episode")
    for cloud, key, share in ((False, "ratio", 1.0), (True, "ratio_cloud", 0.5)):
        for hand in args.hands:
            for obj in args.ratio_objects:
                steps = args.block_steps if not cloud else args.block_steps // 3
                r = bench_ratio(hand, obj, cloud, t_ratio * share, steps)
                results[key].append(r)
                print(f"{hand:9s} {obj:8s} {str(cloud):5s} {r['raw_steps_per_s']:16.0f} {r['env_steps_per_s']:12.0f} "
                      f"{r['ratio']:6.3f}  ({r['ratio_min']:.2f}-{r['ratio_max']:.2f})  {r['ratio_without_resets']:.3f}, "
                      f"{r['reset_ms']:.2f}, {r['steps_per_episode']:.1f}")
    c = bench_cloud(args.hands, args.cloud_objects, 0.4 * args.seconds)
    results["cloud"] = c
    print(f"\ncloud: camera {c['camera']['width']}x{c['camera']['height']} ({c['camera']['rays']} rays), "
          f"capture median {c['ms_median']:.3f} ms/frame (best of 3 per frame; p90 {c['ms_p90']:.3f}; single shot "
          f"{c['ms_single_shot_median']:.3f}), rays cast median "
          f"{c['rays_cast_median']:.0f}, hits median {c['hits_median']:.0f}, frames with >= 1300 hits "
          f"{100 * c['frac_frames_ge_1300_hits']:.0f}%")
    print(f"  interleaved subset: culled cast {c.get('culled_ms_median', float('nan')):.3f} ms vs brute force (all rays) "
          f"{c.get('brute_ms_median', float('nan')):.3f} ms (identical hits); with hand meshes (forearm) "
          f"{c.get('with_hand_meshes_ms_median', float('nan')):.3f} ms, mesh share of hits "
          f"{100 * c.get('hand_mesh_hit_share_median', float('nan')):.0f}%; legacy 64x48 camera "
          f"{c.get('legacy_ms_median', float('nan')):.3f} ms for {c.get('legacy_hits_median', float('nan')):.0f} hits")
    for row in c["per_combo"]:
        print(f"  {row['hand']:9s} {row['object']:8s} {row['ms_median']:.3f} ms  cast {row['rays_cast_median']:5.0f}  "
              f"hits {row['hits_median']:5.0f} (min {row['hits_min']}, >=1300 in {100 * row['frac_frames_ge_1300_hits']:.0f}%)")
    bench_run.write(args.json, figures(results), results)


if __name__ == "__main__":
    main()
