"""The four LeRobot CLIs on the catching sim (``--robot.type=telecatch_sim``), as real subprocesses:
lerobot-record (synthetic operator as the teleoperator) writes a dataset that LeRobotDataset reloads with
the collector's schema and whose every frame a plain TelecatchEnv reproduces; lerobot-replay re-runs one
of its episodes on the same object path; lerobot-train trains dp_u3r on it; lerobot-rollout runs that
checkpoint with DAIM and the novice operator; lerobot-teleoperate drives the sim. Each CLI start costs
~15 s of imports on a quiet 2-core VM."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

BIN = Path(sys.executable).parent
OBJECTS = ("ball", "cup")
N_EPISODES = 3
EPISODE_STEPS = 30  # 0.5 s catches keep the CLIs short
REPO = "local/telecatch_robot_demo"


def run_cli(args: list[str], timeout: int = 300) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    return out


def robot_args(log_dir: Path, objects=OBJECTS, seed: int = 0) -> list[str]:
    return ["--robot.type=telecatch_sim", f"--robot.objects=[{','.join(objects)}]", f"--robot.seed={seed}",
            f"--robot.episode_steps={EPISODE_STEPS}", f"--robot.log_dir={log_dir}"]


def read_jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    base = tmp_path_factory.mktemp("robot_record")
    root, logs = base / "dataset", base / "logs"
    # LeRobot's default episode_time_s / reset_time_s (60 s each): each episode ends with its catch and
    # each reset phase after the robot's pause, so 3 episodes take ~1 s of loop time, not 5 minutes
    start = time.monotonic()
    run_cli([str(BIN / "lerobot-record"), *robot_args(logs), "--robot.pause_s=0.2", "--teleop.type=telecatch_synthetic",
             "--teleop.profile=expert", f"--dataset.repo_id={REPO}", f"--dataset.root={root}",
             "--dataset.single_task=catch the object", "--dataset.fps=60", f"--dataset.num_episodes={N_EPISODES}",
             "--dataset.video=false", "--dataset.push_to_hub=false", "--play_sounds=false"])
    assert time.monotonic() - start < 150
    return root, logs


def episode_frames(dataset, episode: int) -> dict[str, np.ndarray]:
    """Every column of one episode as (T, ...) arrays (float32 as LeRobot hands them out)."""
    from_idx = dataset.meta.episodes["dataset_from_index"][episode]
    to_idx = dataset.meta.episodes["dataset_to_index"][episode]
    rows = [dataset[i] for i in range(from_idx, to_idx)]
    return {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0] if k != "task"}


def test_record_writes_the_collectors_schema_and_the_envs_frames(recorded):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    from lerobot_telecatch.core.dataset_schema import matches_schema, store_cloud

    root, logs = recorded
    dataset = LeRobotDataset(REPO, root=root)
    assert dataset.num_episodes == N_EPISODES and dataset.fps == 60
    assert matches_schema(dataset.features)  # the collector's keys, dtypes and shapes (the float32 cloud on its grid)
    meta = read_jsonl(root / "meta" / "telecatch_episodes.jsonl")
    assert [m["seed"] for m in meta] == list(range(N_EPISODES))
    assert [m["object"] for m in meta] == [OBJECTS[k % len(OBJECTS)] for k in range(N_EPISODES)]
    for ep, m in enumerate(meta):
        frames = episode_frames(dataset, ep)
        n = len(frames["action"])
        assert n == m["n_frames"] and 0 < n <= EPISODE_STEPS and frames["next.done"][-1]
        # one catch per episode: a plain env with the episode's seed, stepped with the stored actions,
        # gives every stored observation (the cloud as the collector stores it) and the outcome
        env = TelecatchEnv(hand="shadow", object=m["object"], launch_mode="throw", episode_steps=EPISODE_STEPS,
                           point_cloud=True, randomize=True, render_mode=None)
        obs, _ = env.reset(seed=m["seed"])
        for t in range(n):
            np.testing.assert_array_equal(frames["observation.state"][t], obs["agent_pos"])
            np.testing.assert_array_equal(frames["observation.environment_state"][t], obs["environment_state"])
            np.testing.assert_array_equal(frames["observation.point_cloud"][t],
                                          store_cloud(obs["point_cloud"]).astype(np.float32))
            obs, reward, terminated, truncated, info = env.step(frames["action"][t])
            assert frames["next.reward"][t] == np.float32(reward)
            assert bool(frames["next.done"][t]) == (terminated or truncated)
        assert terminated or truncated
        assert bool(frames["next.success"][-1]) == info["is_success"] == m["success"]
        env.close()
    catches = read_jsonl(logs / "catches.jsonl")
    assert [c["seed"] for c in catches] == list(range(N_EPISODES)) and all(c["finished"] for c in catches)


def test_replay_reproduces_the_object_path(recorded, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, _ = recorded
    episode = 1
    meta = read_jsonl(root / "meta" / "telecatch_episodes.jsonl")[episode]
    run_cli([str(BIN / "lerobot-replay"), *robot_args(tmp_path, objects=(meta["object"],), seed=meta["seed"]),
             f"--dataset.repo_id={REPO}", f"--dataset.root={root}", f"--dataset.episode={episode}",
             "--play_sounds=false"])
    replayed = read_jsonl(tmp_path / "catches.jsonl")[0]
    recorded_path = episode_frames(LeRobotDataset(REPO, root=root), episode)["observation.environment_state"][:, :3]
    assert replayed["seed"] == meta["seed"] and replayed["steps"] == len(recorded_path)
    assert replayed["success"] == meta["success"] and replayed["dropped"] == meta["dropped"]
    # object_path: the launch, then after each step; the recorded frames hold the launch and all but the last
    np.testing.assert_allclose(np.asarray(replayed["object_path"])[:-1], recorded_path, atol=1e-6, rtol=0)


def test_teleoperate_drives_the_sim(tmp_path):
    run_cli([str(BIN / "lerobot-teleoperate"), *robot_args(tmp_path, objects=("ball",)),
             "--teleop.type=telecatch_synthetic", "--fps=60", "--teleop_time_s=2"])
    catches = read_jsonl(tmp_path / "catches.jsonl")
    assert catches and catches[0]["seed"] == 0 and catches[0]["steps"] > 0
    assert [c["catch"] for c in catches] == list(range(len(catches)))  # catches follow each other
    path = np.asarray(catches[0]["object_path"])
    assert np.linalg.norm(path[-1] - path[0]) > 0.01  # the object flew


@pytest.mark.slow
def test_train_on_recorded_then_rollout_with_daim(recorded, tmp_path):
    root, _ = recorded
    out_dir = tmp_path / "train"
    run_cli([str(BIN / "lerobot-train"), "--policy.type=dp_u3r", f"--dataset.repo_id={REPO}",
             f"--dataset.root={root}", "--steps=2", "--batch_size=2", "--num_workers=0", "--log_freq=1",
             "--save_freq=2", f"--output_dir={out_dir}", "--policy.push_to_hub=false", "--wandb.enable=false",
             "--policy.device=cpu"])
    ckpt = out_dir / "checkpoints" / "last" / "pretrained_model"
    logs = tmp_path / "rollout"
    log = run_cli([str(BIN / "lerobot-rollout"), *robot_args(logs, objects=("ball",)), "--robot.operator=novice",
                   f"--policy.path={ckpt}", "--policy.daim.mixer=daim", "--policy.n_action_steps=1",
                   "--fps=60", "--duration=3", "--device=cpu", "--play_sounds=false"])
    assert "Rollout finished" in log
    catches = read_jsonl(logs / "catches.jsonl")
    assert catches and catches[0]["seed"] == 0 and catches[0]["steps"] > 0
    assert catches[0]["deadlines"] == catches[0]["steps"] - 1  # every tick but the launch had a deadline
    # DAgger with a (silent) UDP glove as the correction device: corrections start on DAgger's keyboard
    # keys (no keyboard here), so this records the autonomous frames, tagged intervention=False
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dagger_root, repo = tmp_path / "dagger", "local/rollout_telecatch_dagger"
    run_cli([str(BIN / "lerobot-rollout"), "--strategy.type=dagger", "--strategy.record_autonomous=true",
             "--teleop.type=telecatch_glove_udp", "--teleop.port=0", *robot_args(tmp_path / "dagger_logs", ("ball",)),
             "--robot.operator=novice", "--robot.pause_s=0.2", f"--policy.path={ckpt}", "--policy.daim.mixer=daim",
             "--policy.n_action_steps=1", f"--dataset.repo_id={repo}", f"--dataset.root={dagger_root}",
             "--dataset.single_task=catch", "--dataset.fps=60", "--dataset.video=false", "--dataset.push_to_hub=false",
             "--fps=60", "--duration=4", "--device=cpu", "--play_sounds=false"])
    dataset = LeRobotDataset(repo, root=dagger_root)
    assert dataset.num_frames > 0 and "intervention" in dataset.features
    assert {"observation.point_cloud", "observation.teleop_action", "next.success"} <= set(dataset.features)
    meta = read_jsonl(dagger_root / "meta" / "telecatch_episodes.jsonl")
    assert sum(m["n_frames"] for m in meta) == dataset.num_frames  # every stored frame belongs to a catch


@pytest.mark.slow
def test_kill_9_keeps_every_saved_episode_and_resume_continues(tmp_path):
    pytest.importorskip("deepdiff", reason="lerobot-record --resume needs LeRobot's deepdiff extra: "
                        "pip install 'lerobot[deepdiff-dep]==0.6.1'")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, repo = tmp_path / "dataset", "local/telecatch_killed"
    args = [str(BIN / "lerobot-record"), *robot_args(tmp_path / "logs", objects=("ball",)), "--robot.pause_s=0.1",
            "--teleop.type=telecatch_synthetic", f"--dataset.repo_id={repo}", f"--dataset.root={root}",
            "--dataset.single_task=catch", "--dataset.fps=60", "--dataset.video=false",
            "--dataset.push_to_hub=false", "--play_sounds=false"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([*args, "--dataset.num_episodes=100"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    meta = root / "meta" / "telecatch_episodes.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and (not meta.exists() or len(read_jsonl(meta)) < 2):
        time.sleep(0.2)
    proc.kill()  # SIGKILL: no finally, no finalize
    proc.wait()
    saved = LeRobotDataset(repo, root=root)
    assert saved.num_episodes >= 2
    n_saved, frames = saved.num_episodes, saved.num_frames
    assert int(saved[frames - 1]["episode_index"]) == n_saved - 1  # the last saved episode reads back
    run_cli([*args, "--dataset.num_episodes=1", "--resume=true"])
    resumed = LeRobotDataset(repo, root=root)
    assert resumed.num_episodes == n_saved + 1
    assert read_jsonl(meta)[-1]["seed"] == n_saved  # the next catch, not a repeat of seed 0
    out = subprocess.run([*args, "--dataset.num_episodes=1", "--resume=true", "--robot.point_cloud=false"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode != 0 and "observation.point_cloud: in the dataset, not recorded now" in out.stderr
    assert LeRobotDataset(repo, root=root).num_episodes == n_saved + 1  # nothing written


@pytest.mark.slow
def test_record_from_a_udp_glove_holds_its_last_command_when_it_goes_silent(tmp_path):
    """lerobot-record --teleop.type=telecatch_glove_udp over a real UDP socket: a glove streams one pose
    during episode 0 and falls silent after it; every stored action is that pose's retargeted command
    (episode 1's held, never the silent glove's zeros)."""
    import socket
    import threading

    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_telecatch.daim.glove_protocol import ANGLE_LIMITS, GloveFrame
    from lerobot_telecatch.daim.glove_udp import GloveUDPSender
    from lerobot_telecatch.daim.retarget import WristPose
    from lerobot_telecatch.daim.teleoperators import retargeter_for

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    lo, hi = ANGLE_LIMITS[:, 0], ANGLE_LIMITS[:, 1]
    wire = lambda x: np.asarray(x, np.float32).astype(np.float64)  # noqa: E731  (the packet carries float32)
    angles, wrist_pos, wrist_quat = wire(lo + 0.3 * (hi - lo)), wire([0.02, -0.01, 0.03]), wire([1.0, 0, 0, 0])
    expected = retargeter_for("shadow").action(angles, WristPose(wrist_pos, wrist_quat)).astype(np.float32)
    root, meta = tmp_path / "dataset", tmp_path / "dataset" / "meta" / "telecatch_episodes.jsonl"
    stop = threading.Event()

    def stream() -> None:  # 60 Hz until episode 0 is saved
        with GloveUDPSender(port=port) as glove:
            seq = 0
            while not stop.is_set() and not meta.exists():
                seq += 1
                glove.send_frame(GloveFrame(seq=seq, timestamp=seq / 60, angles=angles, wrist_pos=wrist_pos,
                                            wrist_quat=wrist_quat))
                time.sleep(1 / 60)

    sender = threading.Thread(target=stream, daemon=True)
    sender.start()
    try:
        run_cli([str(BIN / "lerobot-record"), *robot_args(tmp_path / "logs", objects=("ball",)), "--robot.pause_s=0.5",
                 "--teleop.type=telecatch_glove_udp", f"--teleop.port={port}",
                 "--dataset.repo_id=local/telecatch_glove", f"--dataset.root={root}", "--dataset.single_task=catch",
                 "--dataset.fps=60", "--dataset.num_episodes=2",
                 "--dataset.video=false", "--dataset.push_to_hub=false", "--play_sounds=false"])
    finally:
        stop.set()
        sender.join()
    dataset = LeRobotDataset("local/telecatch_glove", root=root)
    actions = np.stack([np.asarray(dataset[i]["action"]) for i in range(dataset.num_frames)])
    np.testing.assert_array_equal(actions, np.broadcast_to(expected, actions.shape))
    episodes = read_jsonl(meta)
    assert episodes[0]["held_ticks"] == 0 and episodes[1]["held_ticks"] > episodes[1]["n_frames"] // 2
