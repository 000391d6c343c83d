"""BENCHMARKS.md's generated block, from the bench scripts' JSON documents (see bench/_common.py).

Pure functions: ``render_block`` turns {name: document} into markdown, ``replace_block`` puts that
markdown between the markers of a file's text and leaves every other byte as it was.
"""
from __future__ import annotations

BEGIN = "<!-- bench:generated:begin -->"
END = "<!-- bench:generated:end -->"
NOTE = ("<!-- Written by `make bench` (bench/run_all.py) from outputs/bench/*.json: "
        "edits between these markers are overwritten. -->")
NO_RUN = "No `make bench` run recorded yet: `make bench` (or `python bench/run_all.py`) fills in this block."


def cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def with_unit(number: str, unit: str) -> str:
    return number + ("" if not unit else unit if unit == "%" else f" {unit}")


def format_value(value: float | None, unit: str = "") -> str:
    if value is None:
        return "-"
    size = abs(value)
    digits = 0 if size >= 100 else 1 if size >= 10 else 2 if size >= 1 else 3
    return with_unit(f"{value:.{digits}f}", unit)


def format_target(target: str | None, unit: str = "") -> str:
    return with_unit(target, unit) if target else "-"


def format_met(met: bool | None) -> str:
    return "-" if met is None else "yes" if met else "**no**"


def describe_machine(m: dict | None) -> str:
    if not m:
        return "unknown machine"
    ram = f", {m['ram_gb']:g} GB RAM" if m.get("ram_gb") else ""
    gpu = f", GPU {m['gpu']}" if m.get("gpu") else ", no GPU"
    versions = ", ".join(f"{k} {m[k]}" for k in ("python", "torch", "mujoco", "lerobot") if m.get(k))
    return f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores{ram}{gpu}; {versions}"


def format_command(doc: dict) -> str:
    return f"`{cell(doc['command'])}`" if doc.get("command") else "-"


def status(doc: dict) -> str:
    if doc.get("failed"):
        return f"**failed**: {doc['failed']}"
    if "figures" not in doc:
        return "no figures: JSON from an older version of the script"
    return "ok"


def format_load(doc: dict) -> str:
    start, end = doc.get("load_avg_start"), doc.get("load_avg_end")
    return f"{start[0]:.2f} -> {end[0]:.2f}" if start and end else "-"


def date_lines(docs: dict[str, dict]) -> list[str]:
    dates = sorted(doc["started_utc"] for doc in docs.values() if doc.get("started_utc"))
    if not dates:
        return []
    return [f"Date: {dates[0]}" + (f" to {dates[-1]}" if dates[-1] != dates[0] else "") + "."]


def machine_lines(docs: dict[str, dict]) -> list[str]:
    described = {name: describe_machine(doc["machine"]) for name, doc in docs.items()
                 if isinstance(doc.get("machine"), dict) and "figures" in doc}
    if len(set(described.values())) <= 1:
        return [f"Machine: {text}." for text in set(described.values())]
    return [f"Machine ({name}): {text}." for name, text in described.items()]


def run_table(docs: dict[str, dict]) -> list[str]:
    rows = ["| script | command | started | load avg (1 min) | status |", "|---|---|---|---|---|"]
    for name, doc in docs.items():
        rows.append(f"| {name} | {format_command(doc)} | {doc.get('started_utc', '-')} | "
                    f"{format_load(doc)} | {cell(status(doc))} |")
    return rows


def figure_table(docs: dict[str, dict]) -> list[str]:
    rows = ["| figure | target | measured | met | command |", "|---|---|---|---|---|"]
    for name, doc in docs.items():
        command = format_command(doc)
        if not doc.get("figures"):
            why = "no figures" if status(doc) == "ok" else status(doc)
            rows.append(f"| {name}: {cell(why)} | - | - | - | {command} |")
        for i, fig in enumerate(doc.get("figures", [])):
            unit = fig.get("unit", "")
            rows.append(f"| {cell(fig['label'])} | {cell(format_target(fig.get('target'), unit))} | "
                        f"{cell(format_value(fig.get('value'), unit))} | {format_met(fig.get('met'))} | "
                        f"{command if i == 0 else 'same'} |")
    return rows


def render_block(docs: dict[str, dict]) -> str:
    """The generated block's markdown (without the markers) for {script name: JSON document}."""
    lines = [NOTE, "", "## Latest `make bench` run", ""]
    if not docs:
        return "\n".join(lines + [NO_RUN]) + "\n"
    header = date_lines(docs) + machine_lines(docs)
    lines += header + [""] * bool(header) + run_table(docs) + [""] + figure_table(docs)
    return "\n".join(lines) + "\n"


def intro_end(text: str) -> int:
    """Offset just after the first paragraph that follows the title (the start, if there is none)."""
    offset, seen_text = 0, False
    for line in text.splitlines(keepends=True):
        blank = not line.strip()
        if seen_text and (blank or line.startswith("#")):
            return offset
        if not blank and not line.startswith("# "):
            seen_text = True
        offset += len(line)
    return offset


def replace_block(text: str, block: str) -> str:
    """``text`` with ``block`` between the markers; the markers go after the intro paragraph if absent."""
    wrapped = f"{BEGIN}\n{block.rstrip()}\n{END}"
    start, end = text.find(BEGIN), text.find(END)
    if start >= 0 and end > start:
        return text[:start] + wrapped + text[end + len(END):]
    if start >= 0 or end >= 0:
        raise ValueError(f"expected both {BEGIN} and {END}, in that order")
    at = intro_end(text)
    head, tail = text[:at], text[at:]
    before = "" if not head or head.endswith("\n\n") else "\n" if head.endswith("\n") else "\n\n"
    after = "\n" if tail and not tail.startswith("\n") else ""
    return head + before + wrapped + "\n" + after + tail
