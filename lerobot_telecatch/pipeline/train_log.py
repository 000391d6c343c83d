"""``lerobot-train``'s console output -> loss curves (CSV + tensorboard).

LeRobot 0.6.1 logs a line per ``log_freq`` steps, e.g.
``step:150 smpl:5K ep:96 epch:0.19 loss:1.162 grdn:1.062 lr:2.5e-05 updt_s:0.563 ... loss_recon:0.148``
(the policy's loss dict - DP-U3R's ``loss_noise`` / ``loss_recon`` - is appended), and writes to
wandb only. With wandb off, this parser is how the pipeline keeps the curves: every numeric
``key:value`` pair of those lines, by step. Progress bars (``123/3000 [``) are parsed separately.
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

_LOG_LINE = re.compile(r"\bstep:(\d+(?:\.\d+)?[KMB]?)\s+(.*)")
_PAIR = re.compile(r"([A-Za-z_][\w/]*):(-?[\d.]+(?:e[-+]?\d+)?)([KMB]?)(?=\s|$)")
_PROGRESS = re.compile(r"(\d+)/(\d+) \[")
_SUFFIX = {"": 1, "K": 1e3, "M": 1e6, "B": 1e9}


def _number(text: str, suffix: str = "") -> float:
    return float(text) * _SUFFIX[suffix]


def parse_train_log(text: str) -> list[dict[str, float]]:
    """Every LeRobot training log line as {"step": .., "loss": .., ...}, in order of appearance.

    LeRobot prints steps from 1000 on rounded ("step:2K"); a rounded step is replaced by the previous
    step plus the spacing of the lines before it whenever that agrees with the rounding (lines come
    every ``log_freq`` steps; a resumed run starts a new count)."""
    rows: list[dict[str, float]] = []
    spacing = None
    for segment in re.split(r"[\r\n]", text):
        match = _LOG_LINE.search(segment)
        if not match:
            continue
        token = match.group(1)
        suffix = token[-1] if token[-1] in _SUFFIX and token[-1] else ""
        step = _number(token.rstrip("KMB"), suffix)
        if rows:
            prev = rows[-1]["step"]
            if suffix and spacing and abs(prev + spacing - step) <= _SUFFIX[suffix] / 2 / 10 ** _decimals(token):
                step = prev + spacing
            elif step > prev:
                spacing = step - prev if not suffix else spacing
        row = {"step": step}
        for key, value, unit in _PAIR.findall(match.group(2)):
            row[key] = _number(value, unit)
        rows.append(row)
    return rows


def _decimals(token: str) -> int:
    """Digits after the point of a rounded number ("2.5K" -> 1)."""
    digits = token.rstrip("KMB")
    return len(digits.split(".")[1]) if "." in digits else 0


def last_progress(text: str) -> tuple[int, int] | None:
    """The last ``done/total`` of a tqdm bar in ``text``."""
    found = _PROGRESS.findall(text)
    return (int(found[-1][0]), int(found[-1][1])) if found else None


def write_curves(rows: list[dict[str, float]], csv_path: str | Path, tensorboard_dir: str | Path | None = None) -> Path:
    """The parsed rows as a CSV (one column per key) and, optionally, tensorboard scalars ``train/<key>``."""
    csv_path = Path(csv_path)
    keys = ["step"] + sorted({k for r in rows for k in r} - {"step"})
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(keys)
        for r in rows:
            writer.writerow([r.get(k, "") for k in keys])
    if tensorboard_dir is not None and rows:
        from torch.utils.tensorboard import SummaryWriter

        with SummaryWriter(log_dir=str(tensorboard_dir)) as tb:
            for r in rows:
                for k, v in r.items():
                    if k != "step":
                        tb.add_scalar(f"train/{k}", v, int(r["step"]))
    return csv_path
