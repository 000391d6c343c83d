"""The robot's observation features and the dataset columns they become.

LeRobot's record / rollout loops turn every ``float`` robot feature into one entry of
``observation.state`` and treat every tuple-shaped feature as a camera (``(H, W, C)`` or an error). Our
observations are arrays that must keep their own columns (the collector's schema,
``core.dataset_schema.dataset_features``): each is declared as an ``ArrayFeature``, a tuple (its shape, so
LeRobot's rollout keeps it among the policy inputs) that also carries the dataset spec it is stored
with; ``lerobot_hooks`` stores it under ``observation.<key>``.

Robot observation keys (``get_observation``), with their dataset columns:
  ``state``              -> ``observation.state``              (S,) base + hand joint positions
  ``environment_state``  -> ``observation.environment_state``  (31,) object pose / velocities, palm, tips
  ``point_cloud``        -> ``observation.point_cloud``        (1300, 3) world frame, m (if point_cloud)
  ``teleop_action`` / ``teleop_valid`` / ``object_dynamics`` / ``object_relative`` (with an operator: DAIM's reference,
                            exactly as ``lerobot-eval --env.operator=...`` gives it)
and per frame, from the step the frame's action took: ``next.reward``, ``next.success``, ``next.done``,
``episode_split`` (0), as the collector writes them.
"""
from __future__ import annotations

from functools import lru_cache

from ..core import keys as K


class ArrayFeature(tuple):
    """A robot observation feature that is an array, not a camera: ``tuple(self)`` is its shape; ``spec``
    is its dataset feature (dtype, shape, names); ``columns`` the extra per-frame dataset columns that come
    with it (the outcome columns ride on ``state``)."""

    def __new__(cls, shape, spec: dict | None = None, columns: dict | None = None):
        return super().__new__(cls, tuple(shape))

    def __init__(self, shape, spec: dict | None = None, columns: dict | None = None):
        self.spec = dict(spec) if spec is not None else {"dtype": "float32", "shape": tuple(shape), "names": None}
        self.columns = dict(columns or {})

    def __getnewargs__(self):  # copy / deepcopy / pickle keep the spec
        return (tuple(self), self.spec, self.columns)

    def __repr__(self) -> str:
        return f"ArrayFeature({tuple(self)}, dtype={self.spec['dtype']})"


OUTCOME_COLUMNS = ("next.reward", "next.success", "next.done", "episode_split")
# robot observation key -> the env observation key it carries
ENV_KEYS = {"state": K.AGENT_POS, "environment_state": K.ENV_STATE, "point_cloud": K.POINT_CLOUD,
            K.TELEOP_ACTION: K.TELEOP_ACTION, K.TELEOP_VALID: K.TELEOP_VALID, K.OBJECT_DYNAMICS: K.OBJECT_DYNAMICS,
            K.OBJECT_RELATIVE: K.OBJECT_RELATIVE}
DATASET_KEYS = {"state": K.OBS_STATE, "environment_state": K.OBS_ENV_STATE, "point_cloud": K.OBS_POINT_CLOUD,
                K.TELEOP_ACTION: K.TELEOP_ACTION_KEY, K.TELEOP_VALID: K.TELEOP_VALID_KEY,
                K.OBJECT_DYNAMICS: K.OBJECT_DYNAMICS_KEY, K.OBJECT_RELATIVE: K.OBJECT_RELATIVE_KEY}


@lru_cache(maxsize=8)
def hand_names(hand: str) -> tuple[tuple[str, ...], tuple[str, ...], int]:
    """(state names, actuator names, points per cloud) of a hand in the catching scene (cached)."""
    from lerobot_env_telecatch.catch_env import make_config
    from lerobot_env_telecatch.scene import build_scene

    cfg = make_config(hand=hand, object="ball")
    _, idx = build_scene(cfg)
    return tuple(idx.joint_names), tuple(idx.actuator_names), cfg.n_points


def observation_features(hand: str, point_cloud: bool, operator: bool) -> dict[str, ArrayFeature]:
    """The robot's ``observation_features``: every value an ``ArrayFeature`` with the collector's spec."""
    from ..core.dataset_schema import dataset_features

    state_names, action_names, n_points = hand_names(hand)
    schema = dataset_features(list(state_names), list(action_names), n_points=n_points)
    outcome = {k: schema[k] for k in OUTCOME_COLUMNS}
    feats = {"state": ArrayFeature(schema[K.OBS_STATE]["shape"], schema[K.OBS_STATE], outcome),
             "environment_state": ArrayFeature(schema[K.OBS_ENV_STATE]["shape"], schema[K.OBS_ENV_STATE])}
    if point_cloud:
        feats["point_cloud"] = ArrayFeature(schema[K.OBS_POINT_CLOUD]["shape"], schema[K.OBS_POINT_CLOUD])
    if operator:
        n = len(action_names)
        feats[K.TELEOP_ACTION] = ArrayFeature((n,), {"dtype": "float32", "shape": (n,), "names": list(action_names)})
        feats[K.TELEOP_VALID] = ArrayFeature((1,), {"dtype": "float32", "shape": (1,), "names": None})
        feats[K.OBJECT_DYNAMICS] = ArrayFeature((6,), {"dtype": "float32", "shape": (6,), "names": [
            f"object_{kind}_vel_{a}" for kind in ("lin", "ang") for a in "xyz"]})
        feats[K.OBJECT_RELATIVE] = ArrayFeature((4,), {"dtype": "float32", "shape": (4,), "names": [
            "object_palm_distance", *(f"object_rel_vel_{a}" for a in "xyz")]})
    return feats


def action_features(hand: str) -> dict[str, type]:
    """``{"<actuator>.pos": float}``: LeRobot's rollout keeps only ``.pos`` / ``.vel`` action keys, and our
    teleoperators send exactly these (plus ``teleop_valid``, read by ``send_action``)."""
    return {f"{name}.pos": float for name in hand_names(hand)[1]}
