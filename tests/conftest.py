"""Shared test set-up and fixtures."""
import os

import pytest

# MuJoCo picks its OpenGL backend once, when it is first imported: choose headless EGL before any test
# module imports mujoco (lerobot_env_telecatch sets the same default, but only if it is imported first).
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def policy_dataset_root(tmp_path_factory):
    """A small real LeRobotDataset ("telecatch/policy-test") rolled out of the real env (tests/policy_fixtures.py)."""
    from policy_fixtures import write_rollout_dataset

    root = tmp_path_factory.mktemp("policy_dataset") / "telecatch_policy_test"
    write_rollout_dataset(root)
    return root


@pytest.fixture
def one_torch_thread():
    """Small CPU models run much faster on one torch thread; restores the count afterwards."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
