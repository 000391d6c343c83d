"""Collate session 12's eval-teleop runs (issue 15 with the default policies and the `anchored` mixer) with
session 9's tables code: per-profile tables, the target checks, paired tests and the Pareto picture.

    python results/session12_agency/collate.py results/session12_agency/evals results/session12_agency
    # reads <evals>/<run>_<part>/ (`expert_headline`, `expert_ours`, ...; `novice_headline` is session 11's
    # committed run, copied); writes <out>/tables.md, <out>/summary.json and <out>/pareto_all.png, and pairs
    # each `reference_clip` row (`<run>_clip`) with its unclipped mixer
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SESSION9 = Path(__file__).resolve().parents[1] / "session9_agency" / "collate.py"
_spec = importlib.util.spec_from_file_location("session9_collate", SESSION9)
collate = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(collate)

CHOSEN = "anchored:authority_rise_s=0.25,slip_margin_m=0.02"   # PROTOCOL.md, addition 21:17
P = collate.POLICY
collate.OURS.clear()
collate.OURS.update({"anchored (chosen)": f"{CHOSEN}:{P}", "guarded": f"guarded:{P}", "daim beta_v=1": f"daim:{P}:beta_v=1",
                     "daim reference_clip=1": f"daim:reference_clip=1:{P}",          # PROTOCOL.md, addition 00:05
                     "guarded reference_clip=1": f"guarded:reference_clip=1:{P}"})
CLIPPED = {f"daim:reference_clip=1:{P}": collate.DAIM, f"guarded:reference_clip=1:{P}": f"guarded:{P}"}
collate.ROWS[:] = [r for r in collate.ROWS if r[0] not in (f"handover:{P}",)] + [
    (f"{CHOSEN}:{P}", "`anchored` rise 0.25 s, margin 2 cm (ours, chosen on the dev set)"),
    (f"anchored:{P}", "`anchored` defaults (secondary)"),
    (f"daim:reference_clip=1:{P}", "`daim` reference_clip = 1 (addition 00:05)"),
    (f"guarded:reference_clip=1:{P}", "`guarded` reference_clip = 1 (addition 00:05)")]


def clip_pairs(evals: Path) -> list[str]:
    """Each clipped row paired with the same mixer unclipped on the same throws (exact McNemar)."""
    lines = []
    for run in sorted({p.name.rsplit("_", 1)[0] for p in evals.glob("*_clip")}):
        _, outcomes = collate.load_run(evals, run)
        for clipped, plain in CLIPPED.items():
            pr = collate.paired(outcomes, plain, clipped)
            if pr:
                lines.append(f"- {run}: `{clipped}` caught {pr['only_second']} throws `{plain}` dropped, dropped "
                             f"{pr['only_first']} it caught (n = {pr['n']}); exact McNemar p "
                             + ("< 0.001" if pr["p"] < 0.001 else f"= {pr['p']:.3f}"))
    return lines

if __name__ == "__main__":
    collate.main(sys.argv[1], sys.argv[2])
    pairs = clip_pairs(Path(sys.argv[1]))
    if pairs:
        tables = Path(sys.argv[2]) / "tables.md"
        tables.write_text(tables.read_text() + "\n#### `reference_clip = 1` against the same mixer unclipped\n\n"
                          + "\n".join(pairs) + "\n")
        print("\n".join(pairs))
