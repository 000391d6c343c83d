"""``DAIMConfig``: the shared-autonomy knobs a policy config carries (``--policy.daim.mixer=daim``), and the
registry through which stage 4 (``lerobot_telecatch.daim``) attaches its mixer to a stage-3 policy.

The policies (stage 3) hold a ``DAIMConfig`` and call ``attach_denoise_hook`` when its mixer is not
``none``; ``lerobot_telecatch.daim.denoise_hook`` registers the implementation when it is imported (LeRobot's
plugin discovery imports it through ``lerobot_telecatch.plugins``). So stage 3 never imports stage 4.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

MIXERS = ("none", "teleop", "daim", "switch", "forward_diffuse", "handover", "guarded", "steady", "anchored",
          "adaptive")
EARNED_AUTHORITY_MIXERS = ("guarded", "steady", "anchored")  # the mixers whose operator weight is earned tick by tick


@dataclass
class DAIMConfig:
    """Every knob of the shared-autonomy mixer. Defaults: the paper's DAIM hyper-parameters.

    mixer: which integration runs inside the denoising loop (one flag for the baselines):
      ``none`` policy only; ``teleop`` the reference only (alpha = 1 at every step);
      ``daim`` Eqs. 11-14; ``switch`` a DexterityGen-style hard threshold (alpha jumps 0 -> 1 once the
      object is slow, u < ``switch_u``, and the step fraction k/K exceeds ``switch_step_fraction``);
      ``forward_diffuse`` Yoneda et al. 2023: diffuse the reference forward to ``forward_ratio`` of
      the noise schedule, then let the policy denoise it (no blending afterwards);
      ``handover`` (ours, beyond the paper): DAIM (Eqs. 11-14) while the object flies; once it is secure in
      the hand (within ``secure_distance_m`` of the palm and slower than ``secure_speed_mps`` in the palm's
      frame, ``observation.object_relative``) the operator takes the arm (the first ``arm_dims`` action
      dimensions: weight ``hold_arm_alpha``) and the fingers get DAIM's weight computed from the object's
      speed *relative to the palm* (sigmoid(u0) ~ 0.73 for an object at rest in the hand; or
      ``hold_hand_alpha``), so an operator carrying a caught object is not silenced by the object's own speed;
      ``guarded`` (ours, session 9): DAIM while the object flies; the operator *earns* authority while the
      object is secure in the hand (``is_secure``, the same test as ``handover``): a per-episode weight w
      rises to 1 over ``authority_rise_s`` while it is secure and falls back to 0 over ``authority_fall_s``
      while it is not (a slipping grasp hands the robot back to the policy within ~0.1 s); every action
      dimension gets max(DAIM's alpha_max, w), ramped over the denoising steps as Eq. 12. w advances once a
      control tick (``select_action``) at ``control_hz`` and restarts at 0 with ``policy.reset()``;
      ``steady`` (ours, session 12): ``guarded`` on a steadied reference: the operator's reference passes a
      critically damped second-order low-pass (two first-order stages at ``steady_cutoff_hz``, updated once a
      control tick) before it is mixed, as surgical teleoperation filters physiological tremor (8-12 Hz):
      a 10 Hz tremor keeps ~4% of its amplitude at 2 Hz, a deliberate 0.5 Hz motion ~94%;
      ``anchored`` (ours, session 12): ``guarded`` whose grasp must also stay where it held the object: the
      closest object-palm distance since the operator's weight was last 0 is the grasp's anchor, and an object
      more than ``slip_margin_m`` farther than it is slipping (not secure), however slowly it drifts;
      ``adaptive`` (ours, session 15): learns over the episodes of a session how much say *this* operator
      earns. Each episode runs one of ``arms`` (mixer specs separated by ``|``, each spec's own overrides by
      ``;``, listed from the least to the most say: by default the policy alone, the paper's DAIM and DAIM
      with beta_v = 1), drawn by Thompson sampling that prefers say: one draw from each arm's Beta(1 + catches,
      1 + drops) posterior (``arm_seed``'s random stream), and the arm with the most say whose draw is within
      ``say_margin`` of the best draw runs (0: plain Thompson sampling, the catch rate alone). The episode's
      outcome, judged by the hook itself (the object ``is_secure`` at the last control tick it saw), updates
      the arm's posterior at the next ``policy.reset()``. With ``say_budget`` (session 19) it explores
      conservatively: an arm with more say runs only while the session keeps ``1 - say_budget`` of the first
      arm's catch rate (``adaptive_arms``). The state lasts for the handle's life (a session),
      not an episode; setting a new config starts it again.

    reference_clip (any mixer; None = the paper, unclipped): the reference, once mapped into the policy's
    normalised action space, is clamped to [-reference_clip, reference_clip] before it is mixed. With MIN_MAX
    action normalisation 1 is the range of the policy's training actions: an operator whose actions leave it
    (the Gaussian experts' against the bounded experts' data) cannot pull the denoiser outside what it learnt.
    """

    mixer: str = "daim"
    beta_v: float = 10.0     # weight of the translational term (Eq. 14)
    beta_w: float = 0.1      # weight of the rotational term (Eq. 14)
    u0: float = 1.0          # adjustment coefficient (Eq. 13)
    v0: float = 1.0          # linear-speed normaliser, m/s (Eq. 14)
    w0: float = 10.0         # angular-speed normaliser, rad/s (Eq. 14)
    switch_u: float = 1.0            # switch: teleop takes over when u < switch_u (DAIM's alpha_max = 0.5 point)
    switch_step_fraction: float = 0.5  # switch: ... at steps with k / K > this fraction
    forward_ratio: float = 0.45      # forward_diffuse: fraction of the training noise schedule
    secure_distance_m: float = 0.10  # handover: "secure" = object this close to the palm (the env's holding
                                     # tolerance, SuccessConfig.tolerance) ...
    secure_speed_mps: float = 0.3    # handover: ... and slower than this in the palm's frame
    hold_arm_alpha: float = 1.0      # handover: the operator's weight on the arm once the object is secure
    hold_hand_alpha: float | None = None  # handover: the fingers' weight once secure; None = DAIM's Eq. 13 on
                                          # the relative speed, 0 = the policy keeps the grip
    arm_dims: int = 6                # handover: the first arm_dims action dimensions move the arm (base x..yaw)
    authority_rise_s: float = 0.5    # guarded: seconds of a secure grasp for the operator's weight to reach 1
    authority_fall_s: float = 0.1    # guarded: seconds of an insecure grasp for it to fall back to 0
    control_hz: float = 60.0         # guarded / steady: control ticks per second (the env's 60 Hz): w's and
                                     # the filter's clock
    steady_cutoff_hz: float = 2.0    # steady: the reference filter's per-stage cutoff (Hz)
    slip_margin_m: float = 0.01      # anchored: how much farther than its anchor the object may drift (m)
    reference_clip: float | None = None  # every mixer: clamp the normalised reference to [-c, c]; None = unclipped
    arms: str = "none|daim|daim:beta_v=1"  # adaptive: the mixer specs it chooses among, "|"-separated, ";" inside one
    arm_seed: int = 0                # adaptive: the seed of its Thompson-sampling stream
    say_margin: float = 0.02         # adaptive: catch rate an arm with more say may give up against the best draw
    say_budget: float | None = None  # adaptive: share of the first arm's catches the session may give up in all
                                     # (conservative exploration); None = unbounded (session 15)

    def __post_init__(self) -> None:
        if self.mixer not in MIXERS:
            raise ValueError(f"mixer={self.mixer!r}; expected one of {MIXERS}")
        for name in ("v0", "w0"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)} must be > 0 (a normalisation constant)")
        if not 0.0 < self.forward_ratio <= 1.0:
            raise ValueError(f"forward_ratio={self.forward_ratio}; expected a fraction in (0, 1]")
        for name in ("hold_arm_alpha", "hold_hand_alpha"):
            value = getattr(self, name)
            if value is not None and not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}={value}; expected a weight in [0, 1]")
        for name in ("authority_rise_s", "authority_fall_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}={getattr(self, name)}; expected a duration >= 0 (s)")
        if not self.slip_margin_m >= 0:
            raise ValueError(f"slip_margin_m={self.slip_margin_m}; expected a distance >= 0 (m)")
        if self.reference_clip is not None and not self.reference_clip > 0:
            raise ValueError(f"reference_clip={self.reference_clip}; expected a bound > 0 (normalised units) or None")
        if not self.control_hz > 0:
            raise ValueError(f"control_hz={self.control_hz}; expected a rate > 0 (Hz)")
        if not 0 < self.steady_cutoff_hz < self.control_hz / 2:
            raise ValueError(f"steady_cutoff_hz={self.steady_cutoff_hz}; expected a frequency in (0, control_hz / 2) Hz")
        if self.arm_dims < 0:
            raise ValueError(f"arm_dims={self.arm_dims}; expected a count >= 0")
        if not 0.0 <= self.switch_step_fraction <= 1.0:
            raise ValueError(f"switch_step_fraction={self.switch_step_fraction}; expected a fraction in [0, 1]")
        if not 0.0 <= self.say_margin < 1.0:
            raise ValueError(f"say_margin={self.say_margin}; expected a catch-rate margin in [0, 1)")
        if self.say_budget is not None and not 0.0 <= self.say_budget < 1.0:
            raise ValueError(f"say_budget={self.say_budget}; expected a share of catches in [0, 1) or None")
        if self.mixer == "adaptive":
            arm_configs(self)  # one clear error for a bad arm list, at construction


def arm_specs(cfg: DAIMConfig) -> list[str]:
    """``adaptive``'s arms as written: the "|"-separated mixer specs of ``cfg.arms``, stripped (their labels)."""
    return [spec.strip() for spec in cfg.arms.split("|")]


def arm_configs(cfg: DAIMConfig) -> list[DAIMConfig]:
    """``adaptive``'s arms: each "|"-separated spec of ``cfg.arms`` as a DAIMConfig (its overrides written with
    ";" instead of ","), every field it leaves unset taken from ``cfg``. An empty list, an unknown field or a
    nested ``adaptive`` is one ValueError naming ``arms``."""
    from dataclasses import asdict

    specs = arm_specs(cfg)
    if len(specs) < 2 or not all(specs):
        raise ValueError(f"arms={cfg.arms!r}; expected at least two mixer specs separated by '|', e.g. "
                         "'none|daim|daim:beta_v=1'")
    inherited = {k: v for k, v in asdict(cfg).items() if k not in ("mixer", "arms")}  # (arm_seed, say_*: unused)
    out = []
    for spec in specs:
        if spec.partition(":")[0] == "adaptive":
            raise ValueError(f"arms={cfg.arms!r}: an arm cannot itself be 'adaptive'")
        try:
            out.append(parse_mixer_spec(spec.replace(";", ","), **inherited))
        except ValueError as err:
            raise ValueError(f"arms={cfg.arms!r}: arm {spec!r}: {err}") from None
    return out


def parse_mixer_spec(spec: str, **defaults) -> DAIMConfig:
    """``"handover"`` or ``"handover:hold_hand_alpha=0,hold_arm_alpha=0.9"``: a mixer with field overrides (each
    converted to the field's type; ``none`` for an optional one), one clear error for an unknown field.
    ``defaults``: DAIMConfig fields for what the spec leaves unset (the spec's own values win)."""
    from dataclasses import fields

    mixer, _, rest = spec.partition(":")
    known = {f.name: f for f in fields(DAIMConfig)}
    kwargs: dict = {**defaults, "mixer": mixer}
    for item in filter(None, rest.split(",")):
        name, eq, value = item.partition("=")
        if not eq or name not in known or name == "mixer":
            raise ValueError(f"mixer spec {spec!r}: {item!r} is not <field>=<value> of a DAIMConfig field "
                             f"(known: {sorted(set(known) - {'mixer'})})")
        default = getattr(DAIMConfig(), name)
        kwargs[name] = None if value.lower() == "none" else (float if default is None else type(default))(value)
    return DAIMConfig(**kwargs)


# ---- the hook registry (filled by stage 4) -------------------------------------------------------------
_ATTACHERS: dict[str, Callable] = {}


def register_denoise_hook(name: str, attach: Callable) -> None:
    """Register ``attach(policy, cfg: DAIMConfig, preprocessor=...)``, the function that puts a mixer
    inside a policy's denoising loop (``lerobot_telecatch.daim.denoise_hook`` registers ``"daim"``)."""
    _ATTACHERS[name] = attach


def attach_denoise_hook(policy, cfg: DAIMConfig, preprocessor=None, hook: str = "daim"):
    """Attach the registered denoising hook ``hook`` to ``policy`` with ``cfg``; a clear error if stage 4
    is not imported (``import lerobot_telecatch.plugins`` imports every stage)."""
    if hook not in _ATTACHERS:
        raise RuntimeError(f"no denoising hook {hook!r} is registered (known: {sorted(_ATTACHERS)}): import "
                           "lerobot_telecatch.plugins (or lerobot_telecatch.daim.denoise_hook) first")
    return _ATTACHERS[hook](policy, cfg, preprocessor=preprocessor)
