"""What the operator wrapper executed, step by step: ``--env.action_log=<path>`` (JSON lines, appended).

One line per ``env.step``, written before the step runs:

  ``pid``              the writing process (lerobot-eval's vector env may run several workers)
  ``episode``          resets seen by this env so far, from 0; ``seed`` the seed of that reset (or null)
  ``step``             control step within the episode, from 0
  ``sent``             (A,) the action the caller (the policy, through lerobot-eval) sent to the env
  ``executed``         (A,) the action the env executed: ``sent``, or the reference when the operator drives
  ``reference``        (A,) the operator's reference in the observation the caller acted on (0 when silent)
  ``reference_valid``  whether that reference was fresh

Values are the float32/float64 numbers as Python floats (``json`` round-trips them exactly). Meant for
checks and debugging, not speed: one line costs a few hundred microseconds.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np


def _floats(x) -> list[float]:
    return [float(v) for v in np.asarray(x).reshape(-1)]


class ActionLog:
    def __init__(self, path: str | Path):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = path.open("a", buffering=1)  # line-buffered: complete lines even if the run is killed
        self.episode, self.seed, self.step = -1, None, 0

    def new_episode(self, seed: int | None) -> None:
        self.episode += 1
        self.seed = None if seed is None else int(seed)
        self.step = 0

    def write(self, sent, executed, reference, valid: bool) -> None:
        row = {"pid": os.getpid(), "episode": self.episode, "seed": self.seed, "step": self.step,
               "sent": _floats(sent), "executed": _floats(executed), "reference": _floats(reference),
               "reference_valid": bool(valid)}
        self.file.write(json.dumps(row) + "\n")
        self.step += 1

    def close(self) -> None:
        if not self.file.closed:
            self.file.close()


def read_action_log(path: str | Path) -> list[dict]:
    """Every line of an action log, in order, with ``sent`` / ``executed`` / ``reference`` as float64 arrays."""
    rows = []
    for line in Path(path).read_text().splitlines():
        row = json.loads(line)
        for key in ("sent", "executed", "reference"):
            row[key] = np.asarray(row[key], dtype=np.float64)
        rows.append(row)
    return rows
