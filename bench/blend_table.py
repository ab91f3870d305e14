"""The README's blending table for one program: cycle time blended and with exact stop, the
largest deviation of the sampled positions from the programmed path, and the largest
per-axis acceleration, jerk and snap from finite differences of the sampled positions
(default limits, smooth profile, 1 ms).

    python bench/blend_table.py PROGRAM [--extruder]

``--extruder`` reads E words as the extruder axis (3-D printer programs) and also reports
E's largest acceleration, jerk and snap from finite differences of its sampled positions,
against its default limits (``planner.limits.DEFAULT_EXTRUDER``).

The deviation is measured independently of the planner: the programmed lines and arcs are
sampled every 0.002 mm into a k-d tree; for each row the segments of its 4 nearest samples
are the candidates, and the distance to each is computed exactly for lines and through a
0.0005 mm polyline (plus its sagitta) for arcs; the nearest sample's distance (an upper
bound) is kept where it is smaller.
"""
import sys, time, math
import numpy as np
from scipy.spatial import cKDTree
import gcode
from gcode.segments import Arc, Line
from planner.limits import DEFAULT_LIMITS as LIM
from planner.trajectory import plan_blocks, sample_blocks

path = sys.argv[1]
EXTRUDER = "--extruder" in sys.argv[2:]
SETTINGS = gcode.Settings(extruder=EXTRUDER)
allsegs = list(gcode.parse_file(path, SETTINGS).segments)
segs = [s for s in allsegs if isinstance(s, (Line, Arc))]
H = 0.002
# dense samples of the programmed path -> candidate segments
pts, ids = [], []
for i, s in enumerate(segs):
    n = max(2, int(math.ceil(s.length / H)) + 1)
    pts.append(s.point(np.linspace(0, s.length, n))); ids.append(np.full(n, i))
tree = cKDTree(np.concatenate(pts)); ids = np.concatenate(ids)

def dist(seg, p):
    if isinstance(seg, Line):
        d = seg.end - seg.start; L2 = d @ d
        u = np.clip(((p - seg.start) @ d) / L2, 0, 1) if L2 > 0 else np.zeros(len(p))
        return np.linalg.norm(p - (seg.start + u[:, None] * d), axis=1)
    # arc/helix: dense polyline of the arc (sagitta bound added)
    n = max(64, int(seg.length / 0.0005))
    q = seg.point(np.linspace(0, seg.length, n + 1))
    ds = seg.length / n
    sag = seg.max_curvature * ds * ds / 8
    best = np.full(len(p), np.inf)
    a, b = q[:-1], q[1:]
    for k in range(0, len(p), 256):
        pp = p[k:k + 256, None, :]
        d = b - a; L2 = (d * d).sum(-1)
        u = np.clip(((pp - a) * d).sum(-1) / np.where(L2 > 0, L2, 1), 0, 1)
        best[k:k + 256] = np.linalg.norm(pp - (a + u[..., None] * d), axis=-1).min(axis=1)
    return best + sag

def measure(blend):
    t0 = time.perf_counter()
    blocks = list(plan_blocks(allsegs, LIM, "smooth", exact_stop=not blend))
    tplan = time.perf_counter() - t0
    dev = 0.0; amax = np.zeros(3); jmax = np.zeros(3); smax = np.zeros(3); tail = None; rows = 0
    emax = np.zeros(4); etail = None
    for chunk in sample_blocks(blocks, 0.001, extrude=0.0 if EXTRUDER else None):
        if EXTRUDER:
            e = chunk.extrude if etail is None else np.concatenate([etail, chunk.extrude])
            for n in range(1, 5):
                if len(e) > n:
                    emax[n - 1] = max(emax[n - 1], float(np.abs(np.diff(e, n)).max()) / 1e-3 ** n)
            etail = e[-4:]
        p = chunk.position
        rows += len(p)
        q = p if tail is None else np.vstack([tail, p])
        if len(q) >= 4:
            amax = np.maximum(amax, (np.abs(np.diff(q, 2, axis=0)) / 1e-6).max(axis=0))
            jmax = np.maximum(jmax, (np.abs(np.diff(q, 3, axis=0)) / 1e-9).max(axis=0))
        if len(q) >= 5:
            smax = np.maximum(smax, (np.abs(np.diff(q, 4, axis=0)) / 1e-12).max(axis=0))
        tail = q[-4:]
        if blend:
            dd, nn = tree.query(p, k=4)
            cand = ids[nn]
            d = dd[:, 0]  # nearest sample: an upper bound
            need = d > 1e-7
            exact = np.full(len(p), np.inf)
            idx = np.flatnonzero(need)
            for j in range(4):
                c = cand[idx, j]
                for sid in np.unique(c):
                    m = idx[c == sid]
                    exact[m] = np.minimum(exact[m], dist(segs[sid], p[m]))
            d = np.where(need, np.minimum(exact, d), d)
            dev = max(dev, float(d.max()))
    return (sum(b.duration for b in blocks[-1:]) + blocks[-1].start, dev, amax, jmax, smax, tplan,
            rows, emax)

tb, dev, ab, jb, sb, pb, rows, eb = measure(True)
te, _, ae, je, se, pe, _, ee = measure(False)
extra = ""
if EXTRUDER:
    E = LIM.extruder
    extra = (f"\te vel/accel/jerk/snap {eb[0]:.4g} {eb[1]:.4g} {eb[2]:.4g} {eb[3]:.4g} "
             f"(exact {ee[0]:.4g} {ee[1]:.4g} {ee[2]:.4g} {ee[3]:.4g}; limits {E.velocity:g} "
             f"{E.acceleration:g} {E.jerk:g} {E.snap:g})")
print(f"{path.split('/')[-1]}\texact {te:.3f}\tblended {tb:.3f}\tspeedup {te/tb:.2f}\tdev {dev:.6f}\t"
      f"axis accel {ab.max():.1f} (exact {ae.max():.1f})\taxis jerk {jb.max():.0f} (exact {je.max():.0f})\t"
      f"axis snap {sb.max():.7g} (exact {se.max():.7g})\trows {rows}\tplan {pb:.1f}s{extra}")
