import json, sys, numpy as np
rows = [r for f in sys.argv[1:] for r in json.load(open(f))]
by = {}
for r in rows: by.setdefault(r["mixer"], []).append(r)
for m, rs in by.items():
    dh, lost_after = [], []
    for r in rs:
        h = [j for j, v in enumerate(r["hold"]) if v]
        if not h: continue
        h = h[0] + 1
        d = np.hypot(np.array(r["d_arm"][h:]), np.array(r["d_hand"][h:]))
        if len(d): dh.append(d.mean())
        if r["dropped"]:
            lost = [j for j in range(h, len(r["hold"])) if not r["hold"][j]]
            if lost: lost_after.append(lost[0])
    print(f"{m:28s} succ {sum(r['success'] for r in rs):3d}/{len(rs)} drop {sum(r['dropped'] for r in rs):3d} ref_hold {np.mean(dh):.3f} lost@ {sorted(lost_after)}")
