"""``telecatch teleop --mixer`` takes eval-teleop's mixer specs, so the live loop runs the same mixers with the
same constants (the chosen ``anchored``, ``reference_clip``); its ``--beta_v`` / ``--beta_w`` fill what a spec
leaves unset."""
import pytest

from lerobot_telecatch.daim.live import TeleopConfig, _daim_config


def test_a_spec_sets_its_fields_and_the_betas_fill_the_rest():
    d = _daim_config(TeleopConfig(mixer="anchored:authority_rise_s=0.25,slip_margin_m=0.02", beta_v=1.0))
    assert (d.mixer, d.authority_rise_s, d.slip_margin_m, d.beta_v, d.beta_w) == ("anchored", 0.25, 0.02, 1.0, 0.1)
    assert d.authority_fall_s == 0.1 and d.reference_clip is None   # the fields nobody named keep their defaults


def test_a_beta_named_in_the_spec_wins_over_the_flag():
    d = _daim_config(TeleopConfig(mixer="daim:beta_v=2,reference_clip=1", beta_v=5.0, beta_w=0.3))
    assert (d.mixer, d.beta_v, d.beta_w, d.reference_clip) == ("daim", 2.0, 0.3, 1.0)


def test_a_bad_spec_names_the_field():
    with pytest.raises(ValueError, match="slip_margin"):
        _daim_config(TeleopConfig(mixer="anchored:slip_margin=0.02"))
