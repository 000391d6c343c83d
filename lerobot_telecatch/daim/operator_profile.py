"""Operator profiles: how good the simulated human is (a shipped ``configs/operators/<name>.json``, a JSON
path, or ``ideal``), and where the expert skill's checkpoint is found. The fields are the paper's four
failure modes (timing, pose, force, retargeting), tremor and the arm's lag; ``synthetic_operator.py``
says how each one acts."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

from ..core.resources import checkout_root, config_names, config_path, package_file

SKILLS = ("expert", "heuristic")


@dataclass
class OperatorProfile:
    """How good the simulated human is. Times in s, lengths in m, angles in rad; ``*_std`` are Gaussian
    standard deviations drawn once per episode (biases are constant)."""

    name: str = "ideal"
    # the catching skill (see the module docstring)
    skill: str = "expert"               # "expert" | "heuristic"
    # the expert skill's checkpoint (``expert_candidates``): None = the shipped expert of the hand; else a
    # path or a shipped checkpoint's name (``{hand}`` is replaced), which wins over the shipped default
    expert_checkpoint: str | None = None
    skill_fallback: str = "heuristic"   # no expert for this hand: "heuristic" (logged) or "error"
    # perception and prediction
    reaction_delay_s: float = 0.0      # the operator sees the scene this late (and nothing before it)
    delay_compensation: float = 0.0    # expert skill: fraction of the delay predicted away (ballistic)
    perception_pos_std_m: float = 0.0   # per-tick noise on the perceived object position
    perception_vel_std_mps: float = 0.0  # per-tick noise on the perceived object velocity
    perception_bias_std_m: float = 0.0  # expert skill: per-episode offset of the perceived object (x, y, z)
    catch_height_m: float = 0.04        # object centre height above the palm at which contact is expected
    # wrist motion (the base follows the wrist)
    wrist_time_constant_s: float = 0.01  # first-order tracking lag of the arm
    max_wrist_speed_mps: float = 3.0
    # heuristic skill: wait a little above, then "give" with the object (match its velocity at contact
    # and decelerate to rest over cushion_time_s), starting cushion_lead_s before contact
    raise_m: float = -0.02
    cushion_time_s: float = 0.25
    cushion_lead_s: float = 0.06
    lead_gain: float = 0.0              # the arm overshoots its command by lead_gain x the remaining error (fast reach)
    palm_pitch_rad: float = 0.15        # tilt the fingertips down (+) so the object rolls into the fingers
    # failure mode: timing
    close_offset_s: float = -0.08        # heuristic: the skilled closing time relative to the predicted contact
    timing_bias_s: float = 0.0          # error on top of it: > 0 closes late, < 0 early
    timing_std_s: float = 0.0
    close_duration_s: float = 0.20      # heuristic: open -> closed at grip level 1
    # failure mode: pose
    pose_std_m: float = 0.0             # wrist / catch-point offset (x and y each)
    pose_z_std_m: float = 0.0           # expert skill: wrist height offset
    orientation_std_rad: float = 0.0    # palm roll / pitch offset
    # failure mode: force (grip level 1 = the calibrated fist / the expert's own flexion)
    grip_level: float = 1.0
    grip_bias: float = 0.0
    grip_std: float = 0.0
    preshape: float = 0.2              # heuristic: flexion held while waiting (0 open, 1 fist)
    # failure mode: retargeting (glove calibration mismatch, per joint)
    retarget_scale_std: float = 0.0
    retarget_offset_std: float = 0.0    # rad
    # tremor
    tremor_pos_m: float = 0.0           # amplitude of the 8-12 Hz wrist tremor, per axis
    tremor_angle_rad: float = 0.0       # amplitude on every finger angle
    tremor_hz: tuple[float, float] = (8.0, 12.0)

    def __post_init__(self) -> None:
        if self.skill not in SKILLS:
            raise ValueError(f"operator profile {self.name!r}: skill={self.skill!r}; expected one of {SKILLS}")
        if self.skill_fallback not in ("heuristic", "error"):
            raise ValueError(f"operator profile {self.name!r}: skill_fallback={self.skill_fallback!r}; "
                             "expected 'heuristic' or 'error'")

    @classmethod
    def from_dict(cls, data: dict) -> "OperatorProfile":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known - {"description", "seed"})
        if unknown:
            raise ValueError(f"unknown operator profile fields {unknown}; known: {sorted(known)}")
        kwargs = {k: v for k, v in data.items() if k in known}
        if "tremor_hz" in kwargs:
            kwargs["tremor_hz"] = tuple(kwargs["tremor_hz"])
        return cls(**kwargs)

    def to_dict(self) -> dict:
        return asdict(self)


def load_profile(name_or_path: str) -> OperatorProfile:
    """A profile by name (the shipped ``configs/operators/<name>.json``, see ``core.resources``), by JSON
    path, or ``ideal`` (no errors)."""
    if name_or_path == "ideal":
        return OperatorProfile()
    path = Path(name_or_path)
    if not path.suffix:
        path = config_path(f"configs/operators/{name_or_path}.json")
    if not path.is_file():
        available = config_names("operators")
        raise FileNotFoundError(f"operator profile {name_or_path!r} not found (looked for {path}); "
                                f"available: {['ideal'] + available}")
    return OperatorProfile.from_dict(json.loads(path.read_text()))


# ---- the expert skill's checkpoint --------------------------------------------------------------------

_EXPERT_CACHE: dict[tuple[str, int], object] = {}


def _load_expert(folder: Path):
    """``ExpertPolicy.load`` cached per (folder, weights mtime): a running training run's new export is
    picked up by the next operator built."""
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy

    key = (str(folder.resolve()), (folder / "expert.safetensors").stat().st_mtime_ns)
    if key not in _EXPERT_CACHE:
        _EXPERT_CACHE.clear()
        _EXPERT_CACHE[key] = ExpertPolicy.load(folder)
    return _EXPERT_CACHE[key]


def expert_candidates(hand: str, profile: OperatorProfile) -> list[Path]:
    """Where the expert skill's checkpoint is looked for, in order. The profile's ``expert_checkpoint`` wins
    when it names one (``{hand}`` replaced): an absolute path; a relative path from the source checkout
    (when the package runs from one), then from the working directory; then a checkpoint shipped in the
    package under that name (``lerobot_telecatch/checkpoints/<name>``, e.g. ``expert_{hand}_seed5``). A named
    checkpoint that is missing is *not* replaced by the shipped default (the profile's ``skill_fallback``
    applies). ``expert_checkpoint: null`` means the shipped expert of the hand (``shipped_expert_dir``)."""
    from lerobot_telecatch.expert.checkpoint import shipped_expert_dir

    if not profile.expert_checkpoint:
        return [shipped_expert_dir(hand)]
    rel = Path(profile.expert_checkpoint.format(hand=hand))
    if rel.is_absolute():
        return [rel]
    roots = [r for r in [checkout_root()] if r is not None and r != Path.cwd()] + [Path.cwd()]
    return [root / rel for root in roots] + [package_file(f"checkpoints/{rel.as_posix()}")]


def resolve_expert(hand: str, profile: OperatorProfile, expert=None):
    """The expert policy the operator's skill uses, or None (then the profile's ``skill_fallback``).
    ``expert``: an ``ExpertPolicy`` or a checkpoint folder; given explicitly it must exist and match."""
    if expert is not None:
        if isinstance(expert, (str, Path)):
            expert = _load_expert(Path(expert))
        if expert.meta.hand != hand:
            raise ValueError(f"expert checkpoint is for hand {expert.meta.hand!r}, the operator drives {hand!r}")
        return expert
    for folder in expert_candidates(hand, profile):
        if (folder / "expert.json").is_file() and (folder / "expert.safetensors").is_file():
            policy = _load_expert(folder)
            if policy.meta.hand == hand:
                return policy
    return None
