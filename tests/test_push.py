"""``telecatch push``: what would be uploaded to the Hub (HfApi patched at the network boundary only)."""
from __future__ import annotations

from pathlib import Path

import huggingface_hub
import pytest

from test_collect_support import EPISODE_STEPS, TEST_OBJECTS, make_tiny_expert

REPO = "someone/telecatch-shadow-test"


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    from lerobot_telecatch.expert.collect import CollectConfig, run

    base = tmp_path_factory.mktemp("push")
    expert = make_tiny_expert(base / "expert")
    root = base / "ds"
    run(CollectConfig(root=str(root), repo_id="local/telecatch", checkpoint=str(expert), objects=list(TEST_OBJECTS),
                      episodes_per_object=2, episode_steps=EPISODE_STEPS, keep_all=True, progress=False))
    return root


@pytest.fixture
def hub(monkeypatch):
    """Record every HfApi call that would go over the network; snapshot the folder at upload time."""
    calls = []

    def recorder(name):
        def fake(self, *args, **kwargs):
            entry = {"name": name, "args": args, "kwargs": kwargs}
            if name == "upload_folder":
                folder = Path(kwargs["folder_path"])
                entry["files"] = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
                entry["readme"] = (folder / "README.md").read_text()
            calls.append(entry)
            return None
        return fake

    for name in ("create_repo", "upload_folder", "upload_file", "create_commit", "create_tag", "delete_tag",
                 "create_branch"):
        monkeypatch.setattr(huggingface_hub.HfApi, name, recorder(name))
    return calls


def test_push_uploads_dataset_and_rendered_card(dataset_root, hub):
    from lerobot_telecatch.expert.card import render_card
    from lerobot_telecatch.expert.push import PushConfig, run

    assert run(PushConfig(root=str(dataset_root), repo_id=REPO)) == 0
    names = [c["name"] for c in hub]
    assert names == ["create_repo", "upload_folder", "delete_tag", "create_tag"]
    create, upload, _, tag = hub
    assert create["kwargs"] == {"repo_id": REPO, "repo_type": "dataset", "private": False, "exist_ok": True}
    up = upload["kwargs"]
    assert up["repo_id"] == REPO and up["repo_type"] == "dataset" and Path(up["folder_path"]) == dataset_root
    files = upload["files"]
    for needed in ("README.md", "meta/info.json", "meta/stats.json", "meta/tasks.parquet",
                   "meta/telecatch_episodes.jsonl", "meta/telecatch_collection.json"):
        assert needed in files
    assert any(f.startswith("data/") and f.endswith(".parquet") for f in files)
    assert any(f.startswith("meta/episodes/") for f in files)
    # the card that goes up is the one rendered from this dataset's metadata, for this repo id
    card = upload["readme"]
    assert card == render_card(dataset_root, repo_id=REPO)
    assert card.startswith("---\nlicense: apache-2.0\n") and "- LeRobot" in card
    assert f'LeRobotDataset("{REPO}"' in card and "Q(tau)" in card
    for name in TEST_OBJECTS:
        assert f"| {name} | catch the falling {name} | 2 (1 / 1) |" in card
    card_data = huggingface_hub.DatasetCard(card).data
    assert card_data.license == "apache-2.0" and "robotics" in card_data.task_categories
    assert tag["args"] == (REPO,) and tag["kwargs"]["tag"] == "v3.0" and tag["kwargs"]["repo_type"] == "dataset"


def test_dry_run_touches_no_network(dataset_root, hub, capsys):
    from lerobot_telecatch.expert.push import PushConfig, run

    assert run(PushConfig(root=str(dataset_root), repo_id=REPO, dry_run=True)) == 0
    assert hub == []
    out = capsys.readouterr().out
    assert "would upload" in out and "meta/info.json" in out and "README.md" in out


def test_push_needs_a_hub_repo_id_and_a_dataset(dataset_root, tmp_path, hub):
    from lerobot_telecatch.expert.push import PushConfig, run

    with pytest.raises(ValueError, match="repo_id"):
        run(PushConfig(root=str(dataset_root)))  # collected as local/telecatch
    with pytest.raises(FileNotFoundError):
        run(PushConfig(root=str(tmp_path / "nothing"), repo_id=REPO))
    assert hub == []
