"""Strands that leave the basin of their held-still state under a motion.

Usage: python3 docs/basins.py STILL.json MOVED.json [TOLERANCE]

Both files are `preload simulate` outputs (.json with "frames") of the same groom: STILL with
`--motion still`, MOVED with a motion that has stopped well before its last frame. A strand
leaves the basin when its last frame in MOVED is more than TOLERANCE (default 1e-3) strand
lengths from its last frame in STILL, both taken in the scalp's frame: MOVED's last frame is
turned back by the motion's final pose, found as the rigid transform of the roots (Kabsch).
For a preloaded groom the still run stays on the groom, so this is "does not come back to the
groom"; without preload it is "does not come back to where the groom sags to".
"""
import json, math, sys


def strands(g, frame):
    out, k = [], 0
    for n in g["curve_vertex_counts"]:
        out.append(frame[k:k + n])
        k += n
    return out


def kabsch(src, dst):
    """Rotation R and translation t with R src + t ~ dst (least squares), 3x3 by power-free SVD
    substitute: Horn's quaternion method."""
    n = len(src)
    cs = [sum(p[i] for p in src) / n for i in range(3)]
    cd = [sum(p[i] for p in dst) / n for i in range(3)]
    S = [[0.0] * 3 for _ in range(3)]
    for a, b in zip(src, dst):
        for i in range(3):
            for j in range(3):
                S[i][j] += (a[i] - cs[i]) * (b[j] - cd[j])
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = S
    N = [
        [xx + yy + zz, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
    ]
    # Largest eigenvector of the symmetric 4x4 N by shifted power iteration.
    shift = sum(abs(v) for row in N for v in row) + 1.0
    q = [1.0, 0.0, 0.0, 0.0]
    for _ in range(500):
        q = [sum((N[i][j] + (shift if i == j else 0.0)) * q[j] for j in range(4)) for i in range(4)]
        norm = math.sqrt(sum(v * v for v in q))
        q = [v / norm for v in q]
    w, x, y, z = q
    R = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    t = [cd[i] - sum(R[i][j] * cs[j] for j in range(3)) for i in range(3)]
    return R, t


def main():
    still, moved = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
    tol = float(sys.argv[3]) if len(sys.argv) > 3 else 1e-3
    groom = strands(still, still["points"])
    a, b = strands(still, still["frames"][-1]), strands(moved, moved["frames"][-1])
    roots = [s[0] for s in groom]
    R, t = kabsch(roots, [s[0] for s in b])
    # The inverse pose: x_local = R^T (x - t).
    back = lambda p: [sum(R[j][i] * (p[j] - t[j]) for j in range(3)) for i in range(3)]
    off = []
    for i, (g, sa, sb) in enumerate(zip(groom, a, b)):
        length = sum(math.dist(p, q) for p, q in zip(g, g[1:]))
        d = max(math.dist(p, back(q)) for p, q in zip(sa, sb)) / length
        if not d <= tol:
            off.append((i, d))
    print(f"{len(off)} of {len(groom)} strands more than {tol:g} L from the still run at the end")
    for i, d in sorted(off, key=lambda x: -x[1]):
        print(f"  strand {i}: {d:.3g} L")


main()
