"""The policy runtime: a LeRobot pretrained policy with its processors, driven one env observation at a
time. Every caller that runs a checkpoint uses it: ``telecatch eval-teleop``, the live loop (in process
and in its policy worker), the pipeline's videos, ``telecatch eval-mse`` and the benches.

    lp = load_policy(path, n_action_steps=1)
    start_episode(lp, seed)          # policy.reset() + the seed of the diffusion prior noise
    action = policy_step(lp, obs)    # (A,) env units
    actions = plan_ahead(lp, obs, 2) # (2, A): this tick's action and the next's, from one fresh chunk

Stage 3: nothing here imports stage 4. The project's policy types are registered by importing their
configuration modules; a shared-autonomy mixer is attached by the caller (``daim.denoise_hook``), and a
checkpoint saved with ``daim.mixer`` set attaches it through the ``core.daim_config`` registry.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.keys import ACTION, OBS_ENV_STATE, OBS_POINT_CLOUD
from ..core.resources import resolve_policy_path

POLICY_CONFIG_MODULES = ("lerobot_telecatch.policies.dp_u3r.configuration_dp_u3r",
                         "lerobot_telecatch.policies.dp3.configuration_dp3")


@dataclass
class LoadedPolicy:
    name: str
    policy: object          # a LeRobot PreTrainedPolicy in eval mode
    preprocessor: object    # env observation batch -> policy inputs (normalised, on the device)
    postprocessor: object   # normalised actions -> env units, on the CPU
    needs_point_cloud: bool
    object_state: str = "privileged"  # the env's object_state setting the policy was trained in


def object_state_of(input_features: dict) -> str:
    """The ``object_state`` setting a policy was trained in, from its ``observation.environment_state``
    input size (31 privileged, 24 tracked, 18 none). No such input, or a size of none of them (a policy of
    another dataset): privileged, the env's default, where a wrong size then fails in the policy itself."""
    feature = input_features.get(OBS_ENV_STATE)
    if feature is None:
        return "privileged"
    return setting_of_size(int(feature.shape[0])) or "privileged"


def setting_of_size(env_state_dim: int) -> str | None:
    """The ``object_state`` setting whose ``environment_state`` has this many values (the env's layouts,
    ``env_state_names``: 31 privileged, 24 tracked, 18 none), None for any other size."""
    from lerobot_env_telecatch.object_state import OBJECT_STATE_MODES, env_state_names

    return {len(env_state_names(m)): m for m in OBJECT_STATE_MODES}.get(env_state_dim)


def register_policy_types() -> None:
    """Register ``dp_u3r`` and ``dp3`` with LeRobot's config registry (idempotent)."""
    for name in POLICY_CONFIG_MODULES:
        importlib.import_module(name)


def set_torch_threads(n: int | None, field: str = "torch_threads") -> None:
    """Pin torch's intra-op thread count; None leaves torch's default (one thread per core)."""
    import torch

    if n is None:
        return
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"{field} must be a positive integer or null, got {n!r}")
    torch.set_num_threads(n)


def load_policy(path: str | Path, device: str = "cpu", n_action_steps: int | None = None,
                name: str = "policy", field: str = "policy_path") -> LoadedPolicy:
    """A saved LeRobot policy (``.../pretrained_model``: diffusion, dp3 or dp_u3r; or the name of a shipped
    one, ``dp_u3r_shadow``) and its processors; ``n_action_steps`` overrides the actions executed per chunk;
    ``field`` names the setting in the error when ``path`` is neither."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    path = resolve_policy_path(path, field=field)
    register_policy_types()
    cfg = PreTrainedConfig.from_pretrained(path)
    cfg.device = device
    if n_action_steps is not None:
        cfg.n_action_steps = n_action_steps
    policy = get_policy_class(cfg.type).from_pretrained(path, config=cfg)
    policy.eval()
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(path),
                                         preprocessor_overrides={"device_processor": {"device": device}})
    return LoadedPolicy(name, policy, pre, post, OBS_POINT_CLOUD in cfg.input_features,
                        object_state_of(cfg.input_features))


def start_episode(lp: LoadedPolicy, seed: int) -> None:
    """Empty the policy's queues and seed the diffusion prior noise: the same episode seed gives the same
    actions in any run, whatever used the global torch RNG before."""
    import torch

    lp.policy.reset()
    torch.manual_seed(seed)


def policy_batch(lp: LoadedPolicy, obs: dict) -> dict:
    """One unbatched env observation -> the preprocessed batch of one (LeRobot's ``preprocess_observation``)."""
    from lerobot.envs.utils import preprocess_observation

    return lp.preprocessor(preprocess_observation({k: np.asarray(v)[None] for k, v in obs.items()}))


def policy_step(lp: LoadedPolicy, obs: dict) -> np.ndarray:
    """One env observation (unbatched) -> one env action (A,), through LeRobot's processors."""
    import torch

    with torch.no_grad():
        action = lp.policy.select_action(policy_batch(lp, obs))
    action = lp.postprocessor(action)
    return np.asarray(action.detach().cpu().numpy()[0], dtype=np.float64)


def plan_ahead(lp: LoadedPolicy, obs: dict, n: int) -> np.ndarray:
    """Plan a fresh chunk on ``obs`` and return its first ``n`` actions (for this tick and the n - 1 after
    it), in env units: (n, A).

    The policy must keep >= n actions per chunk (``n_action_steps >= n``); the rest of the chunk is
    dropped, so every call re-plans. This is what a pipelined controller needs: the chunk planned on
    the observation of tick t is executed from tick t + 1, at its own time index (see ``LookaheadPlan``).
    """
    import torch

    if lp.policy.config.n_action_steps < n:
        raise ValueError(f"plan_ahead(n={n}) needs n_action_steps >= {n}, the policy keeps "
                         f"{lp.policy.config.n_action_steps}: load it with n_action_steps={n}")
    queue = lp.policy._queues[ACTION]
    queue.clear()  # re-plan on this observation whatever is left of the last chunk
    with torch.no_grad():
        first = lp.policy.select_action(policy_batch(lp, obs))  # (1, A) normalised
        rest = [queue.popleft() for _ in range(n - 1)]          # (1, A) each: ticks t + 1 ...
    queue.clear()
    actions = lp.postprocessor(torch.cat([first, *rest]))       # (n, A) env units
    return np.asarray(actions.detach().cpu().numpy(), dtype=np.float64)


class LookaheadPlan:
    """The action schedule of a controller whose inference runs one tick behind the simulation.

    At tick t the plan on obs_t is computed *while* the sim executes tick t's action, so that action
    comes from the plan on obs_{t-1}, taken at its index for tick t (the chunk's second action): the
    observation-to-action delay is one control period and the action is the one planned for that time.
    Tick 0 has no earlier plan; it executes the first action of the plan on obs_0, made before the clock
    starts. ``eval-teleop --policy_delay_ticks=1`` runs this schedule synchronously (reproducible tables);
    ``telecatch teleop --async_inference`` runs it with the policy in another process (real time). Both
    call the policy on obs_0, obs_1, ... in the same order, so with the same seeds they give the same actions.
    """

    def __init__(self):
        self.upcoming: np.ndarray | None = None

    def reset(self) -> None:
        self.upcoming = None

    def action(self, planned_now: np.ndarray, planned_next: np.ndarray) -> np.ndarray:
        """Given the plan on this tick's observation, the action to execute at this tick."""
        act = planned_now if self.upcoming is None else self.upcoming
        self.upcoming = planned_next
        return act
