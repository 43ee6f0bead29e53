import json, sys
# Combines transfer matrices of the same rows on disjoint seeds into one table: the same
# numbers `sim-harness transfer` gives for all the seeds at once (every (row, seed) episode
# is independent of the others).
ms = [json.load(open(f)) for f in sys.argv[1:]]
rows = []
for k, r0 in enumerate(ms[0]["rows"]):
    eps = [e for m in ms for e in m["rows"][k]["episodes"]]
    rows.append((r0["condition"], eps))
seeds = [s for m in ms for s in m["seeds"]]
sec = ms[0]["seconds"]
mean = lambda eps: sum(e["metrics"]["speed_mps"] for e in eps) / len(eps)
ref = mean(rows[0][1])
print(f"| condition | no fall ({len(seeds)} seeds × {sec:g} s) | kept the path | mean speed | speed retained | target |")
print("|---|---|---|---|---|---|")
allok = True
for c, eps in rows:
    n = len(eps); nf = sum(not e["fell"] for e in eps); kp = sum(e["kept_path"] for e in eps)
    v = mean(eps); ret = v / ref if ref > 0 else 0.0
    ok = (not c["in_target"]) or (nf / n >= c["min_no_fall"] and kp / n >= c["min_path"] and ret >= c["min_speed_retained"] and v >= c["min_speed_mps"])
    allok &= ok
    verdict = "(reported)" if not c["in_target"] else ("met" if ok else "**missed**")
    print(f"| {c['name']} | {nf}/{n} | {kp}/{n} | {v:.3f} m/s | {100*ret:.0f} % | {verdict} |")
print(f"\nseeds {seeds[0]}..{seeds[-1]}; every judged row met its target: {allok}")
