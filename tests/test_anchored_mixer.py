"""The ``anchored`` mixer (ours, session 12): ``guarded`` whose secure test also holds the object to where the
grasp held it (``anchored_tick``): hand-computed ticks, then through ``select_action`` of a small
random-weight diffusion policy."""
import pytest
import torch

from lerobot_telecatch.core.daim_config import MIXERS, parse_mixer_spec
from lerobot_telecatch.daim.denoise_hook import attach_daim
from lerobot_telecatch.daim.schedule import DAIMConfig, anchored_tick
from test_guarded_mixer import A, FLYING, HELD, _run, policy  # noqa: F401  (the fixture)

torch.set_num_threads(1)
CFG = DAIMConfig(mixer="anchored")  # 0.5 s up (+1/30 a tick), 0.1 s down (-1/6), 1 cm margin


def test_anchored_is_a_mixer_and_its_margin_is_checked():
    assert "anchored" in MIXERS
    assert parse_mixer_spec("anchored:slip_margin_m=0.02").slip_margin_m == 0.02
    with pytest.raises(ValueError, match="slip_margin_m"):
        DAIMConfig(mixer="anchored", slip_margin_m=-0.01)


def test_a_slow_drift_away_from_the_anchor_is_a_slip():
    w, anchor = 0.0, None
    w, anchor = anchored_tick(w, anchor, [0.05, 0.0, 0.0, 0.05], CFG)      # secure: anchored at 5 cm
    assert (w, anchor) == (pytest.approx(1 / 30), 0.05)
    w, anchor = anchored_tick(w, anchor, [0.04, 0.0, 0.0, 0.05], CFG)      # closer: the anchor follows
    assert (w, anchor) == (pytest.approx(2 / 30), 0.04)
    w, anchor = anchored_tick(w, anchor, [0.049, 0.0, 0.0, 0.02], CFG)     # 9 mm out: still in place
    assert (w, anchor) == (pytest.approx(3 / 30), 0.04)
    # 1.5 cm farther at 0.05 m/s: guarded's test (10 cm, 0.3 m/s) calls it secure, anchored does not
    w, anchor = anchored_tick(w, anchor, [0.055, 0.0, 0.0, 0.05], CFG)
    assert w == pytest.approx(3 / 30 - 1 / 6 if 3 / 30 > 1 / 6 else 0.0) and anchor is None  # back at 0: forgotten
    w, anchor = anchored_tick(w, anchor, [0.055, 0.0, 0.0, 0.05], CFG)      # re-anchored where it now is
    assert (w, anchor) == (pytest.approx(1 / 30), 0.055)


def test_the_anchor_is_kept_while_the_weight_falls_and_a_silent_glove_is_not_secure():
    w, anchor = 0.5, 0.04
    w, anchor = anchored_tick(w, anchor, [0.08, 0.0, 0.0, 0.0], CFG)
    assert (w, anchor) == (pytest.approx(0.5 - 1 / 6), 0.04)
    w, anchor = anchored_tick(w, anchor, [0.045, 0.0, 0.0, 0.0], CFG)      # back in place: earning again
    assert (w, anchor) == (pytest.approx(0.5 - 1 / 6 + 1 / 30), 0.04)
    assert anchored_tick(0.5, 0.04, [0.04, 0.0, 0.0, 0.0], CFG, valid=False) == (pytest.approx(0.5 - 1 / 6), 0.04)
    assert anchored_tick(0.0, None, [0.5, 0.0, 0.0, 3.0], CFG) == (0.0, None)  # in flight: nothing


def test_a_held_still_object_makes_anchored_guarded_bit_for_bit(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    ticks = [FLYING] * 2 + [HELD] * 31 + [FLYING]
    anchored, a_alpha, handle = _run(policy, DAIMConfig(mixer="anchored"), ticks, ref)
    guarded, g_alpha, _ = _run(policy, DAIMConfig(mixer="guarded"), ticks, ref)
    assert a_alpha == g_alpha and all(torch.equal(a, b) for a, b in zip(anchored, guarded))


def test_through_select_action_a_drift_hands_the_robot_back(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    drifting = [[0.04 + 0.003 * k, 0.0, 0.0, 0.05] for k in range(12)]   # 3 mm a tick, slowly, within 10 cm
    _, alphas, handle = _run(policy, DAIMConfig(mixer="anchored"), drifting, ref)
    assert handle.anchors == [pytest.approx(0.070, abs=1e-6)]  # the last re-anchoring (tick 10): where the object was then
    _, g_alphas, _ = _run(policy, DAIMConfig(mixer="guarded"), drifting, ref)
    assert g_alphas[-1] == pytest.approx(12 / 30)        # guarded keeps earning
    # anchored: secure for 4 ticks (up to 9 mm from the 4 cm anchor), then 1.2 cm out: 4/30 - 1/6 < 0, i.e. 0
    # and the anchor forgotten; re-anchored at 5.5 cm the next tick, and so on: a saw-tooth that never builds up
    assert alphas == pytest.approx([k / 30 for k in (1, 2, 3, 4, 0, 1, 2, 3, 4, 0, 1, 2)], abs=1e-6)
    attach_daim(policy, DAIMConfig(mixer="anchored"))
    policy.reset()
    assert handle.anchors is None
