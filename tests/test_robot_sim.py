"""The telecatch_sim Robot in process: the contract, equality with the plain env (observations, cloud,
outcomes), one catch per LeRobot episode in LeRobot's own record_loop, the hooks leaving stock features
untouched, clear errors, and a silent glove over real UDP sockets (record holds, rollout falls back)."""
from __future__ import annotations

import socket
import time

import numpy as np
import pytest

import lerobot_telecatch.plugins  # noqa: F401  (registers telecatch_sim and our teleoperators)
from lerobot_telecatch.robot.config_telecatch_sim import TelecatchSimConfig
from lerobot_telecatch.robot.telecatch_sim import TelecatchSim

STEPS = 15  # short catches (0.25 s)


def make_robot(**kwargs) -> TelecatchSim:
    kwargs.setdefault("episode_steps", STEPS)
    return TelecatchSim(TelecatchSimConfig(**kwargs))


def plain_env(obj="ball", steps=STEPS, point_cloud=True, operator=None):
    if operator is not None:
        from lerobot_telecatch.daim.operator_env import make_teleop_env

        return make_teleop_env(operator=operator, hand="shadow", object=obj, launch_mode="throw",
                               episode_steps=steps, point_cloud=point_cloud, randomize=True, render_mode=None)
    from lerobot_env_telecatch.catch_env import TelecatchEnv

    return TelecatchEnv(hand="shadow", object=obj, launch_mode="throw", episode_steps=steps,
                        point_cloud=point_cloud, randomize=True, render_mode=None)


def as_action(robot: TelecatchSim, vector) -> dict:
    return {k: float(v) for k, v in zip(robot.action_features, vector)}


def test_contract_features_and_no_op_calibration():
    robot = make_robot()
    feats = robot.observation_features
    assert {k: tuple(v) for k, v in feats.items()} == {"state": (30,), "environment_state": (31,),
                                                       "point_cloud": (1300, 3)}
    assert len(robot.action_features) == 26 and all(k.endswith(".pos") for k in robot.action_features)
    assert robot.is_calibrated and robot.calibrate() is None and robot.configure() is None
    with pytest.raises(RuntimeError, match="not connected"):
        robot.get_observation()
    robot.connect()
    obs = robot.get_observation()
    assert {k: v.shape for k, v in obs.items()} == {k: tuple(v) for k, v in feats.items()}
    with pytest.raises(KeyError, match="missing"):
        robot.send_action({"base_x.pos": 0.0})
    sent = robot.send_action(as_action(robot, np.full(26, 0.25)))
    assert sent == as_action(robot, np.full(26, 0.25, np.float32))
    robot.disconnect()
    assert not robot.is_connected


def test_observations_cloud_and_outcome_equal_the_env():
    """The robot's observation (and the dataset frame LeRobot builds from it) is the env's, cloud included."""
    from lerobot.utils.feature_utils import build_dataset_frame, hw_to_dataset_features

    robot, env = make_robot(), plain_env()
    robot.connect()
    obs, _ = env.reset(seed=0)
    features = hw_to_dataset_features(robot.observation_features, "observation")
    rng = np.random.default_rng(3)
    for _ in range(STEPS):
        frame = build_dataset_frame(features, robot.get_observation(), "observation")
        np.testing.assert_array_equal(frame["observation.state"], obs["agent_pos"])
        np.testing.assert_array_equal(frame["observation.environment_state"], obs["environment_state"])
        np.testing.assert_array_equal(frame["observation.point_cloud"], obs["point_cloud"])
        action = rng.uniform(-1, 1, 26).astype(np.float32)
        robot.send_action(as_action(robot, action))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    catch = robot.catches[0]
    assert catch.finished and (catch.success, catch.dropped) == (info["is_success"], info["dropped"])
    robot.disconnect()


def test_catches_cycle_objects_and_seeds_without_a_dataset():
    robot = make_robot(objects=["ball", "cup"], seed=5, point_cloud=False, pause_s=2 / 60)
    robot.connect()
    zero = as_action(robot, np.zeros(26))
    while len(robot.catches) < 3:
        robot.get_observation()
        robot.send_action(zero)
    held = [robot.get_observation(), robot.send_action(zero), robot.get_observation(), robot.send_action(zero)]
    np.testing.assert_array_equal(held[0]["environment_state"], held[2]["environment_state"])  # the sim holds
    first = robot.get_observation()  # the 2-tick pause is over: launches catch 3
    assert [(c.catch, c.seed, c.object) for c in robot.catches] == [(0, 5, "ball"), (1, 6, "cup"), (2, 7, "ball")]
    env = plain_env("cup", point_cloud=False)
    np.testing.assert_array_equal(first["environment_state"], env.reset(seed=8)[0]["environment_state"])
    robot.disconnect()


def test_hooks_leave_stock_features_unchanged():
    from lerobot_telecatch.robot import lerobot_hooks

    robot = make_robot()  # installs the hooks and is the active robot
    original_hw = lerobot_hooks._ORIGINAL["hw_to_dataset_features"]
    original_build = lerobot_hooks._ORIGINAL["build_dataset_frame"]
    import lerobot.utils.feature_utils as fu

    stock = {"shoulder.pos": float, "elbow.pos": float, "front": (48, 64, 3), "depth": (48, 64, 1)}
    for prefix in ("observation", "action"):
        assert fu.hw_to_dataset_features(stock, prefix, False) == original_hw(stock, prefix, False)
    features = original_hw(stock, "observation", False)
    values = {"shoulder.pos": 0.5, "elbow.pos": -1.0, "front": np.ones((48, 64, 3), np.uint8),
              "depth": np.zeros((48, 64, 1), np.uint8)}
    ours = fu.build_dataset_frame(features, values, "observation")
    theirs = original_build(features, values, "observation")
    assert ours.keys() == theirs.keys() and all(np.array_equal(ours[k], theirs[k]) for k in ours)
    with pytest.raises(ValueError, match="Camera feature"):  # LeRobot's own error for a non-image tuple
        original_hw({"point_cloud": (1300, 3)}, "observation")
    lerobot_hooks.clear_active(robot)


def _record_episode(robot, dataset, teleop, seconds: float) -> None:
    from lerobot.processor import make_default_processors
    from lerobot.scripts.lerobot_record import record_loop

    teleop_proc, robot_proc, obs_proc = make_default_processors()
    record_loop(robot=robot, events={"exit_early": False}, fps=60, teleop_action_processor=teleop_proc,
                robot_action_processor=robot_proc, robot_observation_processor=obs_proc, dataset=dataset,
                teleop=teleop, control_time_s=seconds, single_task="catch")


def test_record_loop_episodes_are_catches(tmp_path):
    """LeRobot's record_loop: an episode longer than the catch stores the catch's frames only; a discarded
    episode (re-record) launches the same catch again; a saved one the next."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.pipeline_features import aggregate_pipeline_dataset_features, create_initial_features
    from lerobot.processor import make_default_processors
    from lerobot.teleoperators import make_teleoperator_from_config

    from lerobot_telecatch.daim.teleoperators import SyntheticTeleoperatorConfig

    robot = make_robot(point_cloud=False)
    teleop = make_teleoperator_from_config(SyntheticTeleoperatorConfig(profile="expert"))
    _, _, obs_proc = make_default_processors()
    features = {**aggregate_pipeline_dataset_features(obs_proc, create_initial_features(action=robot.action_features),
                                                      use_videos=False),
                **aggregate_pipeline_dataset_features(obs_proc, create_initial_features(
                    observation=robot.observation_features), use_videos=False)}
    with pytest.raises(ValueError, match="--dataset.fps=30"):
        LeRobotDataset.create("local/bad_fps", 30, features=features, root=tmp_path / "bad", robot_type="telecatch_sim")
    assert not (tmp_path / "bad").exists()  # refused before anything was written
    dataset = LeRobotDataset.create("local/robot_loop", 60, features=features, root=tmp_path / "ds",
                                    robot_type="telecatch_sim", use_videos=False)
    teleop.connect()
    robot.connect()
    _record_episode(robot, dataset, teleop, 0.5)  # 30 ticks for a 15-tick catch
    dataset.clear_episode_buffer()
    _record_episode(robot, dataset, teleop, 0.5)
    dataset.save_episode()
    _record_episode(robot, dataset, teleop, 0.5)
    dataset.save_episode()
    dataset.finalize()
    robot.disconnect()
    assert [c.seed for c in robot.catches] == [0, 0, 1]  # the discarded catch ran again
    reread = LeRobotDataset("local/robot_loop", root=tmp_path / "ds")
    lengths = [int(n) for n in reread.meta.episodes["length"]]
    assert lengths == [robot.catches[1].steps, robot.catches[2].steps] and max(lengths) <= STEPS


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _glove_frame(seq: int):
    from lerobot_telecatch.daim.glove_protocol import ANGLE_LIMITS, GloveFrame

    lo, hi = ANGLE_LIMITS[:, 0], ANGLE_LIMITS[:, 1]
    return GloveFrame(seq=seq, timestamp=float(seq) / 60, angles=lo + 0.4 * (hi - lo), wrist_pos=np.zeros(3),
                      wrist_quat=np.array([1.0, 0.0, 0.0, 0.0]))


def test_silent_glove_holds_the_last_command_when_recording():
    from lerobot.teleoperators import make_teleoperator_from_config

    from lerobot_telecatch.daim.glove_udp import GloveUDPSender
    from lerobot_telecatch.daim.teleoperators import GloveUDPTeleoperatorConfig

    port = _free_port()
    teleop = make_teleoperator_from_config(GloveUDPTeleoperatorConfig(port=port, timeout_s=0.05))
    teleop.connect()
    robot = make_robot(point_cloud=False)
    robot.connect()
    with GloveUDPSender(port=port) as glove:
        glove.send_frame(_glove_frame(1))
        time.sleep(0.01)
        robot.get_observation()
        live = teleop.get_action()
        assert live["teleop_valid"] == 1.0
        executed = robot.send_action(live)
        time.sleep(0.08)  # past the 50 ms timeout, no packet
        silent = teleop.get_action()
        assert silent["teleop_valid"] == 0.0
        robot.get_observation()
        assert robot.send_action(silent) == executed  # the last valid command, not the zeros sent
        assert robot.record.held_ticks == 1
    teleop.disconnect()
    robot.disconnect()


def test_silent_glove_operator_falls_back_within_one_tick():
    """``--robot.operator=udp:PORT`` (DAIM in lerobot-rollout): the observation's teleop_valid is 0 from the
    first tick past the glove's timeout (the DAIM hook then gives the policy alone, alpha = 0)."""
    from lerobot_telecatch.daim.glove_udp import GloveUDPSender

    port = _free_port()
    robot = make_robot(point_cloud=False, operator=f"udp:{port}")
    robot.connect()
    zero = as_action(robot, np.zeros(26))
    with GloveUDPSender(port=port) as glove:
        for seq in range(1, 4):
            glove.send_frame(_glove_frame(seq))
            time.sleep(0.005)
            robot.send_action(zero)
            obs = robot.get_observation()
            assert obs["teleop_valid"][0] == 1.0 and np.abs(obs["teleop_action"]).sum() > 0
        time.sleep(0.15)  # silent past the receiver's 100 ms timeout
        robot.send_action(zero)  # the tick's step polls the glove
        obs = robot.get_observation()
        assert obs["teleop_valid"][0] == 0.0 and not obs["teleop_action"].any()
    robot.disconnect()


def test_rollout_policy_input_equals_lerobot_eval():
    """With an operator the rollout's policy input (build_dataset_frame over the robot's observation) holds
    the same keys and values as lerobot-eval's (preprocess_observation over the operator env)."""
    from lerobot.envs.utils import preprocess_observation
    from lerobot.utils.feature_utils import build_dataset_frame, hw_to_dataset_features

    robot = make_robot(operator="novice")
    robot.connect()
    env = plain_env(operator="novice")
    env_obs, _ = env.reset(seed=0)
    features = hw_to_dataset_features(robot.observation_features, "observation")
    for _ in range(5):
        frame = build_dataset_frame(features, robot.get_observation(), "observation")
        evaluated = preprocess_observation({k: np.asarray(v)[None] for k, v in env_obs.items()})
        assert set(frame) == set(evaluated)
        for key in frame:
            np.testing.assert_array_equal(frame[key], evaluated[key][0].numpy())
        action = np.asarray(env_obs["teleop_action"], np.float32)
        robot.send_action(as_action(robot, action))
        env_obs, *_ = env.step(action)
    robot.disconnect()
    env.close()


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match=r"--robot.objects: unknown object 'nope'"):
        TelecatchSimConfig(objects=["ball", "nope"])
    with pytest.raises(ValueError, match=r"--robot.fps=30"):
        TelecatchSimConfig(fps=30)
    with pytest.raises(ValueError, match=r"--robot.hand: unknown hand"):
        TelecatchSimConfig(hand="claw")


def test_tick_monitor_counts_late_ticks_per_catch():
    from lerobot_telecatch.robot.deadlines import RATE_CHECK_TICKS, TickMonitor

    now = [0.0]
    monitor = TickMonitor(60, tolerance=0.1, clock=lambda: now[0])
    gaps = [1 / 60] * 5 + [1.2 / 60] + [1 / 60] * 3  # one tick 20% late
    monitor.tick()
    for gap in gaps:
        now[0] += gap
        monitor.tick()
    assert monitor.snapshot() == (len(gaps), 1)
    monitor.restart()  # a catch start: the gap to it is no deadline
    now[0] += 5.0
    assert monitor.tick() is False and monitor.snapshot() == (len(gaps), 1)
    assert monitor.loop_rate_hz() is None  # not enough ticks yet
    for _ in range(RATE_CHECK_TICKS):
        now[0] += 1 / 30
        monitor.tick()
    # the first 30 gaps: 9 at 1/60 s, 21 at 1/30 s: a loop at 30 Hz (what the robot warns about)
    assert monitor.loop_rate_hz() == pytest.approx(30.0)
    assert monitor.snapshot() == (len(gaps) + RATE_CHECK_TICKS, 1 + RATE_CHECK_TICKS)
