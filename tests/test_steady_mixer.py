"""The ``steady`` mixer (ours, session 12): ``guarded`` on a reference steadied by a critically damped
second-order low-pass (two first-order stages at ``steady_cutoff_hz``). The filter against its analytic
frequency response, its per-element bookkeeping, then through ``select_action`` of a small random-weight
diffusion policy: with a constant reference it is ``guarded`` bit for bit, with a trembling one it mixes the
filter's output."""
import cmath
import math

import numpy as np
import pytest
import torch

from lerobot_telecatch.core.daim_config import MIXERS, parse_mixer_spec
from lerobot_telecatch.daim.denoise_hook import attach_daim
from lerobot_telecatch.daim.schedule import DAIMConfig, lowpass_coefficient, steady_step
from test_guarded_mixer import A, FLYING, HELD, _run, _tick, policy  # noqa: F401  (the fixture)

torch.set_num_threads(1)


def test_steady_is_a_mixer_and_its_cutoff_is_checked():
    assert "steady" in MIXERS
    cfg = parse_mixer_spec("steady:steady_cutoff_hz=3")
    assert cfg.mixer == "steady" and cfg.steady_cutoff_hz == 3.0 and cfg.authority_rise_s == 0.5
    for bad in (0.0, -1.0, 30.0):  # 30 Hz is the Nyquist frequency of the 60 Hz control loop
        with pytest.raises(ValueError, match="steady_cutoff_hz"):
            DAIMConfig(mixer="steady", steady_cutoff_hz=bad)


def test_lowpass_coefficient():
    assert lowpass_coefficient(60.0 * math.log(2.0) / (2.0 * math.pi), 60.0) == pytest.approx(0.5, abs=1e-12)
    assert lowpass_coefficient(2.0, 60.0) == pytest.approx(0.18896, abs=1e-5)  # 1 - exp(-pi / 15)


@pytest.mark.parametrize("freq_hz", [0.5, 2.0, 10.0])
def test_the_filter_has_the_two_stage_frequency_response(freq_hz):
    """A long sinusoid through ``steady_step``: its steady-state amplitude is |H1(e^jw)|^2 with
    H1 = a / (1 - (1 - a) e^-jw), the discrete first-order stage, squared for two in cascade."""
    fs, a = 60.0, lowpass_coefficient(2.0, 60.0)
    t = np.arange(1200) / fs
    x = np.sin(2 * np.pi * freq_hz * t)
    state, out = None, []
    for xi in x:
        state = steady_step(state, torch.tensor([[xi]], dtype=torch.float64), [True], a)
        out.append(state[1].item())
    w = 2 * math.pi * freq_hz / fs
    gain = abs(a / (1 - (1 - a) * cmath.exp(-1j * w))) ** 2
    tail = np.array(out[600:])  # the start-up transient is gone after 10 s
    assert tail.max() == pytest.approx(gain, rel=0.02)
    if freq_hz == 10.0:
        assert gain < 0.05        # tremor: ~4% of its amplitude passes
    if freq_hz == 0.5:
        assert gain > 0.9         # a deliberate motion passes


def test_the_filter_state_per_element():
    a = 0.5
    first = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    state = steady_step(None, first, [True, False], a)          # the first tick: both stages at the reference
    assert torch.equal(state[0], first) and torch.equal(state[1], first)
    nxt = torch.tensor([[3.0, 2.0], [5.0, 7.0]])
    state = steady_step(state, nxt, [True, True], a)
    # element 0 filtered: stage 1 = 1 + 0.5 (3 - 1) = 2, stage 2 = 1 + 0.5 (2 - 1) = 1.5;
    # element 1 had no usable reference before: it starts at this one
    assert state[0].tolist() == [[2.0, 2.0], [5.0, 7.0]] and state[1].tolist() == [[1.5, 2.0], [5.0, 7.0]]
    held = steady_step(state, torch.zeros(2, 2), [False, True], a)  # element 0's glove is silent: kept
    # element 1 from (5, 7) towards 0: stage 1 = 5 - 0.5 * 5 = 2.5, stage 2 = 5 + 0.5 (2.5 - 5) = 3.75
    assert held[1][0].tolist() == [1.5, 2.0] and held[0][1].tolist() == [2.5, 3.5] and held[1][1].tolist() == [3.75, 5.25]
    assert torch.equal(steady_step(held, torch.ones(3, 2), [True] * 3, a)[1], torch.ones(3, 2))  # a new batch


def test_with_a_constant_reference_steady_is_guarded_bit_for_bit(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    ticks = [FLYING] * 2 + [HELD] * 31 + [FLYING]
    steady, s_alpha, _ = _run(policy, DAIMConfig(mixer="steady"), ticks, ref)
    guarded, g_alpha, _ = _run(policy, DAIMConfig(mixer="guarded"), ticks, ref)
    assert s_alpha == g_alpha
    assert all(torch.equal(a, b) for a, b in zip(steady, guarded))
    assert torch.equal(steady[32], ref)  # full authority: exactly the (constant) reference


def test_steady_mixes_the_filtered_reference_and_restarts_with_an_episode(policy):
    handle = attach_daim(policy, DAIMConfig(mixer="steady", authority_rise_s=0.0))  # authority at once
    policy.reset()
    gen = torch.Generator().manual_seed(7)
    refs = [torch.rand(1, A, generator=gen) * 2 - 1 for _ in range(6)]
    a = lowpass_coefficient(2.0, 60.0)
    state = None
    for ref in refs:
        action = policy.select_action(_tick(ref, HELD))
        state = steady_step(state, ref, [True], a)
        assert torch.allclose(action, state[1].to(action), atol=1e-6)  # full authority: the steadied reference
    assert not torch.allclose(action, refs[-1], atol=1e-3)
    policy.reset()
    assert handle.steadied is None and handle.authority is None
    assert torch.allclose(policy.select_action(_tick(refs[0], HELD)), refs[0], atol=1e-6)
