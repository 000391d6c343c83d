"""DAIM shared autonomy (paper Sec. "DAIM", Eqs. 11-14, Algorithm 2).

- ``schedule``: alpha(k), alpha_max, u and every mixer's weights (the pure functions the hook runs),
  including ``handover`` (ours: DAIM in flight, the operator's arm once the object is secure) and ``guarded``
  (ours: DAIM in flight, a weight the operator earns while the grasp is secure and loses when it slips) and
  ``steady`` / ``anchored`` (ours, session 12: ``guarded`` on a tremor-filtered reference / with a slip
  test that holds the object to where the grasp held it); ``earned_authority``: their per-tick state;
  ``adaptive_arms``: the ``adaptive`` mixer (ours, session 15: one of several mixers per episode, learnt
  over a session from how its episodes ended, preferring the operator's say); ``DAIMConfig``
  (``core.daim_config``: the paper's defaults);
- ``denoise_hook``: ``attach_daim(policy, DAIMConfig(mixer=...))`` puts a mixer inside any LeRobot
  diffusion-family policy's denoising loop (``diffusion``, ``dp3``, ``dp_u3r``); ``hook_batch``: what it
  reads from a batch;
- ``operator_env``: the env wrapper that adds the operator's reference to the observation (gym id
  ``lerobot_telecatch/CatchTeleop-v0``, what ``--env.type=telecatch --env.operator=...`` builds);
  ``action_log``: its optional per-step log of what was executed (``--env.action_log``);
- ``retarget``: human glove angles + wrist pose -> each robot hand's actuator targets;
- ``glove_protocol`` / ``glove_udp`` / ``replay``: the glove datagram schema, receiver, recordings;
- ``synthetic_operator``: a seeded simulated human with the paper's four failure modes (its profile in
  ``operator_profile``, its error and prediction models in ``operator_models``, its skills in
  ``operator_skills``);
- ``teleoperators``: LeRobot ``Teleoperator`` types (imported lazily below, for LeRobot's factory);
- ``agency``: how much the robot follows the operator (``ref_distance_flight`` / ``_hold``);
  ``intent``: the intent benchmark (a goal only the operator knows, ``intent_error``);
- ``eval_teleop`` / ``live``: ``telecatch eval-teleop`` and ``telecatch teleop``.
"""
from .schedule import MIXERS, DAIMConfig, alpha_k, alpha_max, dynamic_factor, mix  # noqa: F401

_TELEOP_NAMES = ("GloveUDPTeleoperator", "GloveReplayTeleoperator", "SyntheticTeleoperator",
                 "GloveUDPTeleoperatorConfig", "GloveReplayTeleoperatorConfig", "SyntheticTeleoperatorConfig")


def __getattr__(name):
    # LeRobot's make_device_from_device_class looks the device class up in this package
    if name in _TELEOP_NAMES:
        from . import teleoperators

        return getattr(teleoperators, name)
    if name == "attach_daim":
        from .denoise_hook import attach_daim

        return attach_daim
    raise AttributeError(name)
