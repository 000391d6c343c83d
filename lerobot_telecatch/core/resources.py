"""The files the package ships (``lerobot_telecatch/configs/...``), found through ``importlib.resources``.

They are package data, so they are found the same way in a checkout, an editable install and a
non-editable install from the wheel (no ``Path(__file__).parents[...]``, no checkout needed). The
repository's ``configs`` folder is a symlink to ``lerobot_telecatch/configs`` (the user-facing copy).

The lookup rule of ``config_path(relative)``, in order:

1. an absolute path, or a path that exists from the working directory, is used as given: an explicit
   file always wins, and a user who copies ``configs/pipeline/demo.json`` into their working directory
   (``./configs/pipeline/demo.json``) and edits it gets their copy for ``--preset=demo``;
2. otherwise the shipped file: ``configs/<kind>/<name>.json`` (or ``<kind>/<name>.json``) under the
   installed package.

``config_path`` returns an absolute path, the shipped one even when it does not exist (the caller's
error names it);
``config_names(kind)`` lists the shipped names of a kind (for "expected one of [...]" errors).
"""
from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from pathlib import Path

PACKAGE = "lerobot_telecatch"
CONFIG_KINDS = ("expert", "operators", "pipeline", "policies")
_KEEP = contextlib.ExitStack()   # holds extracted copies alive if the package is imported from a zip
atexit.register(_KEEP.close)


def package_file(relative: str | Path) -> Path:
    """A file or folder shipped inside the installed package, as a real path (``"configs/operators"``)."""
    traversable = resources.files(PACKAGE)
    for part in Path(relative).parts:
        traversable = traversable / part
    if isinstance(traversable, Path):
        return traversable
    return _KEEP.enter_context(resources.as_file(traversable))


def shipped_configs() -> Path:
    """The folder of the shipped configs (``<package>/configs``)."""
    return package_file("configs")


def config_path(relative: str | Path) -> Path:
    """A config file by path: an existing explicit path as given, else the shipped one (rule above).

    ``"configs/pipeline/demo.json"`` and ``"pipeline/demo.json"`` name the same shipped file."""
    path = Path(relative)
    if path.is_absolute() or path.exists():
        return path.absolute()   # absolute: it is handed to subprocesses (lerobot-train) that may run elsewhere
    parts = path.parts[1:] if path.parts[:1] == ("configs",) else path.parts
    return shipped_configs().joinpath(*parts)


def config_names(kind: str, suffix: str = ".json") -> list[str]:
    """The sorted stems of the shipped ``configs/<kind>/*<suffix>`` (``config_names("pipeline")``)."""
    if kind not in CONFIG_KINDS:
        raise ValueError(f"config kind {kind!r}; expected one of {list(CONFIG_KINDS)}")
    folder = shipped_configs() / kind
    return sorted(p.name[: -len(suffix)] for p in folder.iterdir() if p.name.endswith(suffix))


def shipped_policy_names() -> list[str]:
    """The LeRobot policies shipped in ``lerobot_telecatch/checkpoints/<name>`` (folders with a
    ``config.json`` and ``model.safetensors``: ``dp_u3r_shadow``, ...), sorted."""
    folder = package_file("checkpoints")
    return sorted(p.name for p in folder.iterdir()
                  if (p / "config.json").is_file() and (p / "model.safetensors").is_file())


def resolve_policy_path(path_or_name: str | Path, field: str = "policy") -> Path:
    """A LeRobot ``pretrained_model`` folder: an existing path as given, else a shipped policy by name
    (``"dp_u3r_shadow"``). Raises one ValueError naming ``field`` and the expected forms."""
    if not path_or_name:  # e.g. a dict entry '{a (b, c): path}' whose comma split the key: a value of None
        raise ValueError(f"`{field}`={path_or_name!r}: expected a pretrained_model folder or one of "
                         f"{shipped_policy_names()} (in a --policies='{{LABEL: path}}' mapping, a comma or colon "
                         "inside a label splits it: quote the label)")
    path = Path(path_or_name).expanduser()
    if path.exists():
        if not (path / "config.json").is_file():
            raise ValueError(f"`{field}`={str(path_or_name)!r}: the folder has no config.json; expected a "
                             "LeRobot pretrained_model folder (config.json, model.safetensors, processors)")
        return path.absolute()
    names = shipped_policy_names()
    if str(path_or_name) in names:
        return package_file(f"checkpoints/{path_or_name}")
    raise ValueError(f"`{field}`={str(path_or_name)!r}: no such folder and no shipped policy of that name; "
                     f"expected a pretrained_model folder or one of {names}")


def checkout_root() -> Path | None:
    """The source checkout the package runs from (editable install), or None when installed from a wheel.
    Used only to find run outputs a checkout keeps beside the code (``runs/...``)."""
    root = package_file(".").resolve().parent
    return root if (root / "pyproject.toml").is_file() and (root / "env_plugin").is_dir() else None


__all__ = ["CONFIG_KINDS", "checkout_root", "config_names", "config_path", "package_file",
           "resolve_policy_path", "shipped_configs", "shipped_policy_names"]
