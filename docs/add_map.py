"""Add a per-vertex primvar `map` to a preload JSON groom: 1 at the root falling linearly with arc
length to TIP at the tip (the artist's 'compensate less near the tip')."""
import json, math, sys
src, dst, tip = sys.argv[1], sys.argv[2], float(sys.argv[3])
g = json.load(open(src))
pts, counts, out, k = g["points"], g["curve_vertex_counts"], [], 0
for n in counts:
    s = pts[k:k + n]
    arc = [0.0]
    for a, b in zip(s, s[1:]):
        arc.append(arc[-1] + math.dist(a, b))
    out += [1.0 - (1.0 - tip) * a / arc[-1] for a in arc]
    k += n
g.setdefault("primvars", {})["map"] = out
json.dump(g, open(dst, "w"))
print(f"{dst}: {len(counts)} strands, map 1 -> {tip}")
