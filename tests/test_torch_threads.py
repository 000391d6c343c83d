"""``torch_threads``: eval-teleop and the live loop pin torch's intra-op threads (two eval-teleop processes
at torch's default on 2 cores ran ~50x slower), and a bad value is one clear error naming the field."""
import pytest
import torch

from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, evaluate
from lerobot_telecatch.policies.runtime import set_torch_threads


@pytest.fixture
def restore_threads():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_evaluate_pins_the_configured_thread_count(restore_threads):
    torch.set_num_threads(2)
    cfg = EvalTeleopConfig(objects=["ball"], trials=1, mixers=[], include_tele_pure=False,
                           include_policy_only=False, include_baselines=False, progress=False)
    assert evaluate(cfg)["methods"] == {}
    assert torch.get_num_threads() == 1


def test_none_leaves_torch_default(restore_threads):
    torch.set_num_threads(2)
    set_torch_threads(None)
    assert torch.get_num_threads() == 2


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_bad_thread_count_is_one_error_naming_the_field(bad, restore_threads):
    with pytest.raises(ValueError, match=r"torch_threads must be a positive integer or null, got"):
        evaluate(EvalTeleopConfig(objects=["ball"], trials=1, mixers=[], include_tele_pure=False,
                                  include_policy_only=False, include_baselines=False, progress=False,
                                  torch_threads=bad))
