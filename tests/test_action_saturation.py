"""``expert/action_saturation.py``: the fraction of frames each action dimension sits at its bounds."""
from __future__ import annotations

import numpy as np
import pytest

from lerobot_telecatch.expert.action_saturation import bound_fractions, saturation_report, saturation_warning

# tol 1e-3 of the range [-1, 1]: "at a bound" means >= 0.998 or <= -0.998
ACTIONS = np.array([[1.0, 0.0, -1.0],
                    [0.9995, 0.5, -0.2],
                    [0.0, 1.0, -0.9989],
                    [0.997, -0.3, 0.1]])


def test_bound_fractions_count_frames_within_the_tolerance_of_either_bound():
    # by hand: column 0 has 1.0 and 0.9995 at the bound (0.997 is not), column 1 only 1.0, column 2 -1.0, -0.9989
    assert bound_fractions(ACTIONS).tolist() == [0.5, 0.25, 0.5]
    assert bound_fractions(ACTIONS, tol=0.002).tolist() == [0.75, 0.25, 0.5]   # margin 0.004 takes 0.997 in
    # range [-3, 1]: margin 0.004, so >= 0.996 (0.997 counts) and <= -2.996 (none)
    assert bound_fractions(ACTIONS, low=-3.0, high=1.0, tol=1e-3).tolist() == [0.75, 0.25, 0.0]


def test_report_lists_the_dimensions_over_the_limit_worst_first_and_warns():
    rep = saturation_report(ACTIONS, ["x", "y", "z"], limit=0.3)
    assert rep["over_limit"] == ["x", "z"] and rep["passed"] is False and rep["frames"] == 4
    assert rep["fraction_at_bound"] == {"x": 0.5, "y": 0.25, "z": 0.5}
    text = saturation_warning(rep)
    assert "2 of 3 action dimensions" in text and "more than 30% of the 4 frames" in text and "x 50%" in text
    ok = saturation_report(ACTIONS, ["x", "y", "z"], limit=0.5)
    assert ok["passed"] is True and ok["over_limit"] == [] and saturation_warning(ok) is None
    # default names and limit 0.2: all three are over it, worst first, ties in dimension order
    assert saturation_report(ACTIONS)["over_limit"] == ["action[0]", "action[2]", "action[1]"]


@pytest.mark.parametrize("actions,names,match", [
    (np.zeros((0, 3)), None, "at least one frame"),
    (np.zeros(3), None, "expected \\(frames, action_dims\\)"),
    (ACTIONS, ["x", "y"], "2 action names for 3 action dimensions"),
])
def test_bad_input_names_the_expected_form(actions, names, match):
    with pytest.raises(ValueError, match=match):
        saturation_report(actions, names)


@pytest.mark.parametrize("kwargs,match", [({"limit": 20}, "limit=20; expected a fraction of frames in \\[0, 1\\]"),
                                          ({"tol": -0.1}, "tol=-0.1; expected a fraction of the action range")])
def test_bad_limit_or_tolerance_names_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        saturation_report(ACTIONS, **kwargs)
