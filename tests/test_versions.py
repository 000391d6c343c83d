"""The physics version is pinned in both packages, installed as pinned, and recorded beside results."""
import re
from pathlib import Path

import mujoco

from lerobot_telecatch.core.versions import stack_versions

ROOT = Path(__file__).resolve().parents[1]


def _pinned_mujoco(pyproject: Path) -> str:
    found = re.findall(r'"mujoco==([\d.]+)"', pyproject.read_text())
    assert len(found) == 1, f"{pyproject}: expected one exact mujoco pin, found {found}"
    return found[0]


def test_both_packages_pin_the_same_mujoco_and_it_is_the_one_installed():
    env_pin, main_pin = _pinned_mujoco(ROOT / "env_plugin" / "pyproject.toml"), _pinned_mujoco(ROOT / "pyproject.toml")
    assert env_pin == main_pin == mujoco.__version__


def test_stack_versions_reads_the_installed_packages():
    import torch

    versions = stack_versions()
    assert versions["mujoco"] == mujoco.__version__
    assert torch.__version__.startswith(versions["torch"])   # "2.11.0" of "2.11.0+cu130"
    assert stack_versions(("no-such-package-xyz",)) == {"no-such-package-xyz": "not installed"}
