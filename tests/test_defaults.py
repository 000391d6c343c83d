"""core.defaults: the one table of each hand's default checkpoints, and the stages that read it."""
import json

import pytest

from lerobot_telecatch.core.defaults import DEFAULT_CHECKPOINTS, default_checkpoint, default_roles
from lerobot_telecatch.core.resources import package_file, shipped_policy_names


@pytest.mark.parametrize("hand", sorted(DEFAULT_CHECKPOINTS))
def test_every_default_ships_with_the_right_kind_and_hand(hand):
    expert = package_file(f"checkpoints/{default_checkpoint(hand, 'expert')}")
    assert json.loads((expert / "expert.json").read_text())["hand"] == hand
    assert (expert / "expert.safetensors").is_file()
    policy = default_checkpoint(hand, "policy")
    assert policy in shipped_policy_names()
    assert json.loads((package_file(f"checkpoints/{policy}") / "config.json").read_text())["type"] == "dp_u3r"


def test_the_shadow_defaults_are_the_bounded_expert_and_the_policy_trained_on_its_data():
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy, shipped_expert_dir

    assert ExpertPolicy.load(shipped_expert_dir("shadow")).meta.distribution == "beta"
    card = (package_file(f"checkpoints/{default_checkpoint('shadow', 'policy')}") / "README.md").read_text()
    assert "expert_shadow_beta" in card   # the card names the expert whose data it was trained on
    assert default_roles("expert_shadow_beta") == ["shadow expert"] and default_roles("expert_shadow") == []


def test_a_hand_without_an_entry_gets_the_conventional_name_and_a_bad_role_one_error():
    from lerobot_telecatch.expert.checkpoint import shipped_expert_dir
    from lerobot_telecatch.pipeline.config import PipelineConfig
    from lerobot_telecatch.pipeline.stages import shipped_policies

    assert default_checkpoint("linker20", "expert") == "expert_linker20"
    assert not shipped_expert_dir("linker20").exists()
    assert shipped_policies(PipelineConfig(), "linker20") == {}
    with pytest.raises(ValueError, match=r"`role`='critic': expected one of \['expert', 'policy'\]"):
        default_checkpoint("shadow", "critic")


def test_the_pipelines_shipped_rows_run_the_hands_default_policy():
    from lerobot_telecatch.pipeline.config import PipelineConfig
    from lerobot_telecatch.pipeline.stages import SHIPPED_LABEL, shipped_policies

    for hand in DEFAULT_CHECKPOINTS:
        rows = shipped_policies(PipelineConfig(), hand)
        assert rows == {SHIPPED_LABEL: str(package_file(f"checkpoints/{default_checkpoint(hand, 'policy')}"))}
