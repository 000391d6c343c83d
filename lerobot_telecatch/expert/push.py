"""``telecatch push``: upload a collected dataset and its rendered card to the Hugging Face Hub.

Steps (all through ``huggingface_hub.HfApi``): check that the folder opens as a LeRobotDataset, render
the card from the dataset's metadata into ``<root>/README.md``, ``create_repo`` (dataset, exist_ok),
``upload_folder`` (dataset files + README.md in one commit), then tag the revision with LeRobot's
codebase version (``v3.0``; LeRobot's loader resolves that tag). ``--dry_run`` renders the card and
lists what would be uploaded without touching the network. Log in first (``hf auth login``) or pass
``--token``.
"""
from __future__ import annotations

import contextlib
import fnmatch
from dataclasses import dataclass, field
from pathlib import Path

IGNORE_PATTERNS = ["images/*", ".cache/*", "*.tmp-*", "*.tmp"]


@dataclass
class PushConfig:
    root: str = "outputs/datasets/telecatch_shadow"
    repo_id: str | None = None          # default: the repo_id the dataset was collected with
    private: bool = False
    branch: str | None = None
    license: str = "apache-2.0"
    card_template: str | None = None    # default: datasets_cards/telecatch_dataset_card.md.j2
    tag_version: bool = True            # tag the revision with the codebase version (LeRobot reads it)
    token: str | None = None
    dry_run: bool = False
    extra_ignore: list[str] = field(default_factory=list)


def files_to_upload(root: Path, ignore: list[str]) -> list[str]:
    """Relative paths ``upload_folder`` will send (same fnmatch rules as huggingface_hub's filter)."""
    out = []
    for p in sorted(root.rglob("*")):
        if p.is_file():
            rel = p.relative_to(root).as_posix()
            if not any(fnmatch.fnmatch(rel, pat) for pat in ignore):
                out.append(rel)
    return out


def run(cfg: PushConfig) -> int:
    import json

    from huggingface_hub import DatasetCard, HfApi
    from huggingface_hub.errors import RevisionNotFoundError
    from lerobot.datasets.lerobot_dataset import CODEBASE_VERSION, LeRobotDataset

    from .card import render_card

    root = Path(cfg.root)
    collection = root / "meta" / "telecatch_collection.json"
    if not (root / "meta" / "info.json").exists():
        raise FileNotFoundError(f"{root} is not a LeRobotDataset (no meta/info.json)")
    repo_id = cfg.repo_id or json.loads(collection.read_text())["settings"]["repo_id"]
    if "/" not in repo_id or repo_id.startswith("local/"):
        raise ValueError(f"repo_id={repo_id!r}: pass --repo_id=<hf user or org>/<name>")
    ds = LeRobotDataset(repo_id, root=root)  # the folder must open (and be finalized) before we upload it
    n_episodes, n_frames = ds.meta.total_episodes, ds.meta.total_frames
    del ds
    text = render_card(root, repo_id=repo_id, template=cfg.card_template, license=cfg.license)
    card = DatasetCard(text)  # parses the YAML header: a malformed card fails here, not on the Hub
    if card.data.get("license") != cfg.license:
        raise ValueError(f"card licence {card.data.get('license')!r} != --license={cfg.license!r}")
    (root / "README.md").write_text(text)
    ignore = IGNORE_PATTERNS + list(cfg.extra_ignore)
    files = files_to_upload(root, ignore)
    print(f"{'would upload' if cfg.dry_run else 'uploading'} {root} -> https://huggingface.co/datasets/{repo_id} "
          f"({n_episodes} episodes, {n_frames} frames, {len(files)} files incl. README.md)")
    if cfg.dry_run:
        for f in files:
            print("  " + f)
        return 0
    api = HfApi(token=cfg.token)
    api.create_repo(repo_id=repo_id, repo_type="dataset", private=cfg.private, exist_ok=True)
    if cfg.branch:
        api.create_branch(repo_id=repo_id, branch=cfg.branch, repo_type="dataset", exist_ok=True)
    api.upload_folder(repo_id=repo_id, folder_path=str(root), repo_type="dataset", revision=cfg.branch,
                      ignore_patterns=ignore,
                      commit_message=f"Upload Tele-Catch dataset ({n_episodes} episodes) and card")
    if cfg.tag_version:
        with contextlib.suppress(RevisionNotFoundError):
            api.delete_tag(repo_id, tag=CODEBASE_VERSION, repo_type="dataset")
        api.create_tag(repo_id, tag=CODEBASE_VERSION, revision=cfg.branch, repo_type="dataset")
    print(f"pushed https://huggingface.co/datasets/{repo_id}")
    return 0
