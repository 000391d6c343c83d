"""Resumable pipeline state: ``<out>/pipeline_state.json`` records each finished stage with a
fingerprint of the settings it ran with (and of the stages before it). A re-run skips a stage whose
fingerprint is unchanged, and re-runs it (and so everything after it) when its settings changed or
when ``--force`` names it. The file is replaced atomically, so an interrupted run never corrupts it.
"""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

STATE_FILE = "pipeline_state.json"


def fingerprint(settings: dict, upstream: str = "") -> str:
    """A stable hash of a stage's settings (JSON, sorted keys) chained with its upstream fingerprint."""
    text = json.dumps(settings, sort_keys=True, default=str) + "|" + upstream
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class PipelineState:
    def __init__(self, out: str | Path):
        self.path = Path(out) / STATE_FILE
        self.stages: dict[str, dict] = {}
        if self.path.exists():
            self.stages = json.loads(self.path.read_text()).get("stages", {})

    def is_done(self, stage: str, fp: str) -> bool:
        entry = self.stages.get(stage)
        return bool(entry) and entry.get("fingerprint") == fp

    def outputs(self, stage: str) -> dict:
        return dict(self.stages.get(stage, {}).get("outputs", {}))

    def mark_done(self, stage: str, fp: str, outputs: dict, seconds: float) -> None:
        self.stages[stage] = {"fingerprint": fp, "outputs": outputs, "seconds": round(seconds, 1),
                              "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        self._write()

    def _write(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"stages": self.stages}, indent=2, default=str))
        os.replace(tmp, self.path)
