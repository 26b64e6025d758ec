#!/usr/bin/env python3
"""Spoil a clean lasercal dataset the way an outsider would: by editing the
files on disk, with none of lasercal's own code (src/sim/spoil.c is the
project's generator; this is a second, independent one, for issue 15).

    spoil_independent.py CLEAN_DIR OUT_DIR --seed N [--wrong F] [--missing F]
        [--missing-starts K] [--drop-direction] [--kinds k1,k2,...]
        [--outliers F] [--oracle DIR]

Reads CLEAN_DIR/dataset.yaml (lasercal dataset v1, doc/formats.md), writes
OUT_DIR/dataset.yaml and OUT_DIR/spoil.txt, one line per change, indexes in
the NEW dataset.yaml's order:
    wrong I KIND          sample I is wrong (the estimate must not use it)
    noisy I               sample I is right but has a few gross outlier points
                          (it may be kept: the outliers trimmed)
    missing P G D S       the pose (plane, group, direction, step) was deleted
Copies truth.yaml when there is one. --oracle DIR also writes DIR/dataset.yaml
(and truth.yaml): the spoilt dataset without its wrong samples, what a
perfect rejection would leave (its positioning error is what the data left
can do). Python's own random generator
(Mersenne Twister), seeded by --seed: the same seed, the same dataset.

Kinds of wrong sample (--kinds, default all, in turn):
  line         a straight line elsewhere in the image
  arc          a circular arc elsewhere
  shift        the true stripe shifted 3-15 px across itself (a reflection)
  mirror       the true stripe mirrored about a line 2-8 px off it, turned
               0.3-2 deg (a reflection off a tilted surface)
  partial      half the stripe true, the other half shifted 4-15 px
  outliers     the true stripe with 35-60 % of its points 8-80 px off
  copy-plane   the points of another pose of the same plane (other group)
  copy-group   the points of another pose of the same group
  copy-other   the points of a pose on another plane
  wrong-pose   the right stripe with the hand pose of a neighbour of its group
Missing: --missing F deletes that fraction of the poses, at least
--missing-starts of them group start poses (direction -1);
--drop-direction also deletes every step of one direction of one group.
"""
import argparse
import math
import os
import random
import shutil
import sys

try:
    import yaml
except ImportError:  # pragma: no cover
    sys.stderr.write("spoil_independent.py: needs python3-yaml\n")
    sys.exit(77)

KINDS = ["line", "arc", "shift", "mirror", "partial", "outliers",
         "copy-plane", "copy-group", "copy-other", "wrong-pose"]


def load(path):
    with open(path) as f:
        text = f.read()
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    return yaml.load(text, Loader=loader)


def axis(pts):
    """Centre, unit direction and unit normal of a stripe's points."""
    n = len(pts)
    cx = sum(p[0] for p in pts) / n
    cy = sum(p[1] for p in pts) / n
    sxx = sum((p[0] - cx) ** 2 for p in pts)
    syy = sum((p[1] - cy) ** 2 for p in pts)
    sxy = sum((p[0] - cx) * (p[1] - cy) for p in pts)
    a = 0.5 * math.atan2(2 * sxy, sxx - syy)
    d = (math.cos(a), math.sin(a))
    return (cx, cy), d, (-d[1], d[0])


def inside(W, H, u, v, m=2.0):
    return m <= u <= W - 1 - m and m <= v <= H - 1 - m


def far_from(pts, cand, min_px=15.0, min_deg=5.0):
    """cand is not along the true stripe: its mean distance from the true
    stripe's line over 15 px, or its direction over 5 deg off."""
    c, d, nrm = axis(pts)
    c2, d2, _ = axis(cand)
    ang = math.degrees(math.acos(min(1.0, abs(d[0] * d2[0] + d[1] * d2[1]))))
    dist = sum(abs((p[0] - c[0]) * nrm[0] + (p[1] - c[1]) * nrm[1]) for p in cand) / len(cand)
    return ang > min_deg or dist > min_px


def curve_in_image(rng, W, H, n, curved, noise):
    """n points on a random segment or circular arc that lies in the image."""
    diag = math.hypot(W, H)
    for _ in range(2000):
        cu, cv = rng.uniform(0.1, 0.9) * W, rng.uniform(0.1, 0.9) * H
        ang = rng.uniform(0, math.pi)
        L = rng.uniform(0.15, 0.5) * diag
        e = (math.cos(ang), math.sin(ang))
        f = (-e[1], e[0])
        if curved:
            R = rng.uniform(0.4, 1.5) * diag * rng.choice([-1, 1])
        out = []
        for k in range(n):
            t = -L / 2 + L * k / max(1, n - 1)
            if curved:
                phi = t / R
                x = R * math.sin(phi)
                y = R * (1 - math.cos(phi))
            else:
                x, y = t, 0.0
            u = cu + x * e[0] + y * f[0] + rng.gauss(0, noise)
            v = cv + x * e[1] + y * f[1] + rng.gauss(0, noise)
            out.append([u, v])
        if all(inside(W, H, p[0], p[1]) for p in out):
            return out
    return None


def along_order(pts):
    c, d, _ = axis(pts)
    return sorted(range(len(pts)), key=lambda i: (pts[i][0] - c[0]) * d[0] + (pts[i][1] - c[1]) * d[1])


def shifted(pts, off):
    _, _, nrm = axis(pts)
    return [[p[0] + off * nrm[0], p[1] + off * nrm[1]] for p in pts]


def mirrored(pts, dist, deg):
    """Points mirrored about the line through the stripe's centre + dist along
    its normal, turned by deg from the stripe's direction."""
    c, d, nrm = axis(pts)
    a = math.atan2(d[1], d[0]) + math.radians(deg)
    e = (math.cos(a), math.sin(a))
    m = (-e[1], e[0])
    o = (c[0] + dist * nrm[0], c[1] + dist * nrm[1])
    out = []
    for p in pts:
        s = (p[0] - o[0]) * m[0] + (p[1] - o[1]) * m[1]
        out.append([p[0] - 2 * s * m[0], p[1] - 2 * s * m[1]])
    return out


def fmt(x):
    return repr(float(x))


def write_dataset(path, data, samples):
    with open(path, "w") as f:
        f.write("lasercal_dataset: 1\n")
        f.write("laser: %s\n" % data.get("laser", "line"))
        f.write("image_size: [%d, %d]\n" % tuple(data["image_size"]))
        f.write("samples:\n")
        for s in samples:
            f.write("  - plane: %d\n    group: %d\n    direction: %d\n    step: %d\n"
                    % (s["plane"], s["group"], s["direction"], s["step"]))
            f.write("    hand_R: [%s]\n" % ", ".join(fmt(x) for x in s["hand_R"]))
            f.write("    hand_t: [%s]\n" % ", ".join(fmt(x) for x in s["hand_t"]))
            if "point_sigma" in s:
                f.write("    point_sigma: %s\n" % fmt(s["point_sigma"]))
            if "points" in s:
                f.write("    points: [%s]\n" % ", ".join("[%.4f, %.4f]" % (p[0], p[1]) for p in s["points"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("clean")
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--wrong", type=float, default=0.0, help="fraction of the (original) poses made wrong")
    ap.add_argument("--missing", type=float, default=0.0, help="fraction of the poses deleted")
    ap.add_argument("--missing-starts", type=int, default=0)
    ap.add_argument("--drop-direction", action="store_true")
    ap.add_argument("--outliers", type=float, default=0.0,
                    help="fraction of the poses given a few (5-12 %%) gross outlier points, still right")
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--oracle", help="also write the spoilt dataset without its wrong samples here")
    ap.add_argument("--noise", type=float, default=0.3, help="px, of the points of a line or arc elsewhere")
    a = ap.parse_args()
    kinds = [k for k in a.kinds.split(",") if k]
    for k in kinds:
        if k not in KINDS:
            sys.stderr.write("unknown kind %s (of %s)\n" % (k, ",".join(KINDS)))
            return 2
    rng = random.Random(a.seed)
    data = load(os.path.join(a.clean, "dataset.yaml"))
    W, H = data["image_size"]
    S = [dict(s) for s in data["samples"]]
    for s in S:
        s["points"] = [list(map(float, p)) for p in s.get("points", [])]
        s["hand_R"] = list(map(float, s["hand_R"]))
        s["hand_t"] = list(map(float, s["hand_t"]))
    n0 = len(S)

    # deletions first: the wrong samples are chosen among the poses left
    delete = set()
    if a.drop_direction:
        keys = sorted({(s["group"], s["direction"]) for s in S if s["direction"] >= 0})
        g, d = rng.choice(keys)
        delete |= {i for i, s in enumerate(S) if s["group"] == g and s["direction"] == d}
    starts = [i for i, s in enumerate(S) if s["direction"] == -1 and i not in delete]
    rng.shuffle(starts)
    delete |= set(starts[:a.missing_starts])
    n_missing = int(round(a.missing * n0))
    others = [i for i in range(n0) if i not in delete]
    rng.shuffle(others)
    while len(delete) < n_missing and others:
        delete.add(others.pop())
    keep = [i for i in range(n0) if i not in delete]

    n_wrong = int(round(a.wrong * n0))
    cand = [i for i in keep if len(S[i]["points"]) >= 4]
    rng.shuffle(cand)
    wrong = {}
    order = kinds[:]
    rng.shuffle(order)
    k = 0
    orig = {i: [p[:] for p in S[i]["points"]] for i in keep}  # the true stripes, for copies
    for i in cand:
        if len(wrong) >= n_wrong:
            break
        for attempt in range(len(order)):
            kind = order[(k + attempt) % len(order)]
            s = S[i]
            pts = orig[i]
            new = None
            pose = None
            if kind in ("line", "arc"):
                for _ in range(20):
                    c = curve_in_image(rng, W, H, len(pts), kind == "arc", a.noise)
                    if c and far_from(pts, c):
                        new = c
                        break
            elif kind == "shift":
                new = shifted(pts, rng.choice([-1, 1]) * rng.uniform(3, 15))
            elif kind == "mirror":
                new = mirrored(pts, rng.choice([-1, 1]) * rng.uniform(2, 8), rng.choice([-1, 1]) * rng.uniform(0.3, 2))
            elif kind == "partial":
                idx = along_order(pts)
                half = set(idx[len(idx) // 2:] if rng.random() < 0.5 else idx[:len(idx) // 2])
                off = rng.choice([-1, 1]) * rng.uniform(4, 15)
                sh = shifted(pts, off)
                new = [sh[j] if j in half else pts[j] for j in range(len(pts))]
            elif kind == "outliers":
                _, _, nrm = axis(pts)
                new = [p[:] for p in pts]
                for j in rng.sample(range(len(pts)), int(math.ceil(rng.uniform(0.35, 0.6) * len(pts)))):
                    o = rng.choice([-1, 1]) * rng.uniform(8, 80)
                    new[j] = [pts[j][0] + o * nrm[0], pts[j][1] + o * nrm[1]]
            elif kind.startswith("copy-"):
                if kind == "copy-plane":
                    pool = [j for j in keep if S[j]["plane"] == s["plane"] and S[j]["group"] != s["group"]]
                elif kind == "copy-group":
                    pool = [j for j in keep if S[j]["group"] == s["group"] and j != i]
                else:
                    pool = [j for j in keep if S[j]["plane"] != s["plane"]]
                pool = [j for j in pool if j not in wrong and len(orig[j]) >= 4 and far_from(pts, orig[j], 5.0, 1.0)]
                if pool:
                    new = [p[:] for p in orig[rng.choice(pool)]]
            elif kind == "wrong-pose":
                pool = [j for j in keep if S[j]["group"] == s["group"] and j != i and j not in wrong]
                if pool:
                    # the nearest pose of the group: the subtlest swap
                    t = s["hand_t"]
                    j = min(pool, key=lambda j: sum((S[j]["hand_t"][q] - t[q]) ** 2 for q in range(3)))
                    pose = (S[j]["hand_R"][:], S[j]["hand_t"][:])
            if new is not None and not all(inside(W, H, p[0], p[1], 0.0) for p in new):
                new = None  # off the image: the loader would refuse the dataset
            if new is None and pose is None:
                continue
            if new is not None:
                s["points"] = new
            if pose is not None:
                s["hand_R"], s["hand_t"] = pose
            wrong[i] = kind
            k += attempt + 1
            break

    noisy = set()
    n_noisy = int(round(a.outliers * n0))
    for i in [j for j in cand if j not in wrong][:n_noisy]:
        pts = S[i]["points"]
        _, _, nrm = axis(pts)
        for j in rng.sample(range(len(pts)), max(1, int(round(rng.uniform(0.05, 0.12) * len(pts))))):
            o = rng.choice([-1, 1]) * rng.uniform(10, 60)
            p = [pts[j][0] + o * nrm[0], pts[j][1] + o * nrm[1]]
            if inside(W, H, p[0], p[1], 0.0):
                pts[j] = p
        noisy.add(i)

    os.makedirs(a.out, exist_ok=True)
    write_dataset(os.path.join(a.out, "dataset.yaml"), data, [S[i] for i in keep])
    new_index = {i: j for j, i in enumerate(keep)}
    with open(os.path.join(a.out, "spoil.txt"), "w") as f:
        f.write("# spoil_independent.py seed %d wrong %g missing %g missing-starts %d drop-direction %d outliers %g\n"
                % (a.seed, a.wrong, a.missing, a.missing_starts, a.drop_direction, a.outliers))
        for i in sorted(wrong):
            f.write("wrong %d %s\n" % (new_index[i], wrong[i]))
        for i in sorted(noisy):
            f.write("noisy %d\n" % new_index[i])
        for i in sorted(delete):
            s = S[i]
            f.write("missing %d %d %d %d\n" % (s["plane"], s["group"], s["direction"], s["step"]))
    truth = os.path.join(a.clean, "truth.yaml")
    if os.path.exists(truth):
        shutil.copy(truth, os.path.join(a.out, "truth.yaml"))
    if a.oracle:
        os.makedirs(a.oracle, exist_ok=True)
        write_dataset(os.path.join(a.oracle, "dataset.yaml"), data, [S[i] for i in keep if i not in wrong])
        if os.path.exists(truth):
            shutil.copy(truth, os.path.join(a.oracle, "truth.yaml"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
