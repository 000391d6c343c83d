"""The dataset card of a collected Tele-Catch dataset, rendered from the dataset's own metadata.

Template: ``lerobot_telecatch/templates/telecatch_dataset_card.md.j2`` (Jinja2, package data; the
repository's ``datasets_cards/`` links to it); its context comes
from ``meta/info.json`` (LeRobot), ``meta/telecatch_collection.json`` and ``meta/telecatch_episodes.jsonl``
(written by ``telecatch collect``). ``render_card(root)`` returns the Markdown text (with the Hub's YAML
header); ``telecatch collect`` saves it as ``<root>/README.md`` and ``telecatch push`` uploads it.
"""
from __future__ import annotations

import json
from pathlib import Path

CARD_TEMPLATE_NAME = "telecatch_dataset_card.md.j2"
LICENSES = {"apache-2.0": "Apache License 2.0 (https://www.apache.org/licenses/LICENSE-2.0), like LeRobot; the "
                          "simulated assets keep their own licences (see the repository's asset notes)"}


def default_template() -> Path:
    """The shipped ``lerobot_telecatch/templates/telecatch_dataset_card.md.j2`` (package data; the
    repository's ``datasets_cards/`` links to it)."""
    from ..core.resources import package_file

    path = package_file(f"templates/{CARD_TEMPLATE_NAME}")
    if not path.is_file():
        raise FileNotFoundError(f"dataset card template {path} is missing from this install; pass "
                                "--card_template=<path to a telecatch_dataset_card.md.j2>")
    return path


def _names(names) -> str:
    if names is None:
        return "-"
    if isinstance(names, dict):
        names = [n for v in names.values() for n in v]
    names = [str(n) for n in names]
    return ", ".join(f"`{n}`" for n in names)


def card_context(root: str | Path, repo_id: str | None = None, license: str = "apache-2.0") -> dict:
    """Everything the template uses, read from the dataset folder."""
    from ..stats import Rate

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    collection_file = root / "meta" / "telecatch_collection.json"
    if not collection_file.exists():
        raise FileNotFoundError(f"{collection_file} is missing: {root} was not written by `telecatch collect`")
    col = json.loads(collection_file.read_text())
    catch = col["env"]["catch_config"]
    features = [{"key": k, "dtype": v["dtype"], "shape": tuple(v["shape"]), "names": _names(v.get("names"))}
                for k, v in info["features"].items()]
    per = col["counts"]["per_object"]
    acceptance = {name: (Rate(c["q_passed"], c["attempts"]).fmt() if c["attempts"] else "-") for name, c in per.items()}
    tot = col["counts"]["total"]
    mode = catch["launch"]["mode"]
    launch_description = {"drop": "dropped from above the palm",
                           "throw_x": "thrown along the x axis towards the palm",
                           "throw": "thrown towards the palm from a random horizontal direction"}.get(mode, mode)
    try:
        from lerobot_env_telecatch.hands import get_hand

        hand_description = get_hand(col["hand"]).label
    except Exception:  # noqa: BLE001
        hand_description = col["hand"]
    repo_id = repo_id or col["settings"].get("repo_id", "")
    return {
        "title": f"Tele-Catch demonstrations: {col['hand']} hand catching {len(col['objects'])} objects",
        "repo_id": repo_id, "license": license, "license_name": LICENSES.get(license, license),
        "hand": col["hand"], "hand_description": hand_description, "launch_description": launch_description,
        "objects": col["objects"], "tasks": col["tasks"], "counts": col["counts"], "acceptance": acceptance,
        "acceptance_all": Rate(tot["q_passed"], tot["attempts"]).fmt() if tot["attempts"] else "-",
        "quality": col["quality"], "split": col["split"], "catch": catch, "expert": col["expert"],
        "settings": col["settings"], "software": col["software"], "command": col.get("command"),
        "episode_steps": catch["episode_steps"], "n_points": catch["n_points"],
        "fps": info["fps"], "codebase_version": info.get("codebase_version", "v3.0"),
        "total_episodes": info["total_episodes"], "total_frames": info["total_frames"],
        "n_state": info["features"]["observation.state"]["shape"][0],
        "n_action": info["features"]["action"]["shape"][0], "features": features,
        "splits": info.get("splits", {}),
        "saturation": col.get("action_saturation"),  # absent in datasets collected before session 10
    }


def render_card(root: str | Path, repo_id: str | None = None, template: str | Path | None = None,
                license: str = "apache-2.0") -> str:
    import jinja2

    path = Path(template) if template else default_template()
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(path.parent)), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    return env.get_template(path.name).render(**card_context(root, repo_id, license))
