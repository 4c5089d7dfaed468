#!/usr/bin/env python3
"""Sanity checks for the funhouse level (JSON + OBJ/MTL), standard library only.

    python3 tools/check_funhouse.py [levels/funhouse/funhouse.json]

Derived from tools/check_obj.py (the gallery's checker, left unchanged).
Checks:
- JSON: only DESIGN section 2 keys; the cameras convex, concave, focus, wavy,
  grazing, entrance and tour (5..8 points, eye height 1.7, 2 s a point);
  4..7 lights with intensity 4..8; render.max_depth 3;
- OBJ/MTL: finite numbers with at most 5 decimals, indices in range, no
  degenerate triangles, unique group names, every usemtl defined, only
  standard MTL keys, textures 256/512 RGB8 PNGs, vt on textured faces,
  15,000..35,000 triangles; every non-mirror group closed and consistently
  wound (counter-clockwise from outside, positive volume);
- mirrors mirror_convex, mirror_concave, mirror_wavy (and the optional
  mirror_flat): each its own group with its own mirror material (illum 3,
  Kd <= 0.05, Ks >= 0.85, Ns 1000); every face carries vn; every vn unit
  length, agreeing with its facets' winding and with the surface (exact
  analytic radial normals for the cylinders, within 2 degrees of the mesh
  normal for the wavy one); the geometry asked for (radius, arc, height,
  tessellation, amplitude, waves); vn pointing towards the eye of each
  camera that sees the mirror, for every vertex that camera sees; the room
  side open in front of every interior vertex and the back covered by a
  diffuse surface; the sheet's edge sealed by its frame_<name> solids;
- the concave mirror's focal line: in the open hall, >= 1 m from anything
  but floor and ceiling; the camera focus exactly on it at 1.7 m; the
  camera concave on the axis at 1.5 R;
- every camera eye, the spawn and every light inside the building (floor
  below, ceiling above), outside every solid, >= 0.3 m (lights 0.2 m) from
  every surface; what each camera looks at and how much of its view each
  mirror fills; grazing 10..15 degrees from the surface; the tour walkable
  by the player cylinder (r 0.25 m).
Prints a report; exit status 1 when a check fails.
"""
import json
import math
import os
import sys
from checkkit import (FAIL, fail, sub, add, mul, dot, cross, length, norm, parse_mtl, parse_obj,
                      png_info, ray_tri, Grid)


# ---------------------------------------------------------------- parsing

JSON_KEYS = {'name', 'mesh', 'spawn', 'ambient', 'background', 'lights', 'cameras', 'movers', 'render'}


# ---------------------------------------------------------------- geometry


class BVH:
    """Median-split bounding volume hierarchy over triangles, for rays."""

    LEAF = 6

    def __init__(self, tris):
        self.tris = tris
        self.nodes = []      # (lo, hi, left, right, leaf_list)
        cen = [tuple((a[k] + b[k] + c[k]) / 3.0 for k in range(3)) for a, b, c in tris]
        self.root = self._build(list(range(len(tris))), cen)

    def _build(self, idx, cen):
        lo = [min(min(self.tris[i][j][k] for j in range(3)) for i in idx) for k in range(3)]
        hi = [max(max(self.tris[i][j][k] for j in range(3)) for i in idx) for k in range(3)]
        n = len(self.nodes)
        self.nodes.append(None)
        if len(idx) <= self.LEAF:
            self.nodes[n] = (lo, hi, -1, -1, idx)
            return n
        ax = max(range(3), key=lambda k: hi[k] - lo[k])
        idx.sort(key=lambda i: cen[i][ax])
        m = len(idx) // 2
        left = self._build(idx[:m], cen)
        right = self._build(idx[m:], cen)
        self.nodes[n] = (lo, hi, left, right, None)
        return n

    def _visit(self, o, d, tmax):
        inv = [1.0 / d[k] if abs(d[k]) > 1e-30 else 1e30 for k in range(3)]
        stack = [self.root]
        while stack:
            lo, hi, left, right, leaf = self.nodes[stack.pop()]
            t0, t1 = 0.0, tmax
            ok = True
            for k in range(3):
                a = (lo[k] - o[k]) * inv[k]
                b = (hi[k] - o[k]) * inv[k]
                if a > b:
                    a, b = b, a
                if a > t0:
                    t0 = a
                if b < t1:
                    t1 = b
                if t0 > t1 + 1e-9:
                    ok = False
                    break
            if not ok:
                continue
            if leaf is not None:
                yield from leaf
            else:
                stack.append(left)
                stack.append(right)

    def first_hit(self, o, d, tmax=1e9, skip=None):
        best = None
        for i in self._visit(o, d, tmax if best is None else best[0]):
            if skip is not None and skip(i):
                continue
            t = ray_tri(o, d, *self.tris[i])
            if t is not None and t < tmax and (best is None or t < best[0]):
                best = (t, i)
        return best

    def all_hits(self, o, d):
        out = []
        for i in self._visit(o, d, 1e9):
            t = ray_tri(o, d, *self.tris[i])
            if t is not None:
                out.append((t, i))
        return out


def circle_fit(pts):
    """Least-squares circle x^2 + z^2 = 2 a x + 2 b z + c; returns (a, b), R."""
    S = [[0.0] * 3 for _ in range(3)]
    r = [0.0] * 3
    for x, z in pts:
        row = (2 * x, 2 * z, 1.0)
        rhs = x * x + z * z
        for i in range(3):
            for j in range(3):
                S[i][j] += row[i] * row[j]
            r[i] += row[i] * rhs
    # Gauss-Jordan on the 3x3 normal equations
    A = [S[i][:] + [r[i]] for i in range(3)]
    for c in range(3):
        p = max(range(c, 3), key=lambda k: abs(A[k][c]))
        A[c], A[p] = A[p], A[c]
        for k in range(3):
            if k != c:
                f = A[k][c] / A[c][c]
                A[k] = [A[k][j] - f * A[c][j] for j in range(4)]
    a, b, c = (A[i][3] / A[i][i] for i in range(3))
    return (a, b), math.sqrt(c + a * a + b * b)


def distinct(vals, eps=1e-4):
    out = []
    for v in sorted(vals):
        if not out or v - out[-1] > eps:
            out.append(v)
    return out


# ---------------------------------------------------------------- main

# each mirror's own cameras: every vertex they see must have vn towards the
# eye. Other cameras that see a mirror (grazing, entrance, ...) may see limb
# vertices of the faceted surface up to LIMB_DEG past tangent (where the
# smooth surface turns away); those are counted and reported.
MIRROR_CAMERAS = {
    'mirror_convex': ['convex'],
    'mirror_concave': ['concave', 'focus'],
    'mirror_wavy': ['wavy'],
}
LIMB_DEG = 1.0
RIM = 0.05      # vertices this close to the sheet's edge may have the frame in front of them
CAMERA_TARGET = {'convex': 'mirror_convex', 'concave': 'mirror_concave', 'focus': 'mirror_concave',
                 'wavy': 'mirror_wavy', 'grazing': 'mirror_wavy'}


def main(argv):
    jpath = argv[1] if len(argv) > 1 else os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'levels', 'funhouse', 'funhouse.json')
    base = os.path.dirname(jpath)
    J = json.load(open(jpath))
    print('level %s' % jpath)

    # ---- JSON shape
    if set(J) - JSON_KEYS:
        fail('JSON keys not in DESIGN section 2: %s' % sorted(set(J) - JSON_KEYS))
    if set(J['spawn']) != {'eye', 'yaw_deg', 'pitch_deg'}:
        fail('spawn keys %s' % sorted(J['spawn']))
    for i, L in enumerate(J['lights']):
        if set(L) != {'position', 'color', 'intensity'} or len(L['position']) != 3 or len(L['color']) != 3:
            fail('lights[%d] shape' % i)
        elif not 4.0 <= L['intensity'] <= 8.0:
            fail('lights[%d] intensity %g outside 4..8' % (i, L['intensity']))
    if not 4 <= len(J['lights']) <= 7:
        fail('%d lights, expected 4..7' % len(J['lights']))
    if any(abs(a - 0.06) > 0.02 for a in J.get('ambient', [0, 0, 0])):
        fail('ambient %s, expected about 0.06' % J.get('ambient'))
    if J.get('render') != {'max_depth': 3}:
        fail('render %s, expected {"max_depth": 3}' % J.get('render'))
    for need in ('convex', 'concave', 'focus', 'wavy', 'grazing', 'entrance', 'tour'):
        if need not in J['cameras']:
            fail('camera %s missing' % need)
    for name, c in J['cameras'].items():
        if 'path' in c:
            if set(c) - {'fov', 'path', 'seconds_per_point'}:
                fail('cameras.%s keys %s' % (name, sorted(c)))
            if c.get('seconds_per_point') != 2:
                fail('cameras.%s: seconds_per_point %s' % (name, c.get('seconds_per_point')))
            if not 5 <= len(c['path']) <= 8:
                fail('cameras.%s: %d path points' % (name, len(c['path'])))
            for k, pt in enumerate(c['path']):
                if set(pt) != {'eye', 'at'}:
                    fail('cameras.%s.path[%d] keys' % (name, k))
                if abs(pt['eye'][1] - 1.7) > 1e-9:
                    fail('cameras.%s.path[%d] eye height %g' % (name, k, pt['eye'][1]))
        else:
            if set(c) != {'eye', 'at', 'up', 'fov'}:
                fail('cameras.%s keys %s' % (name, sorted(c)))
            if c.get('up') != [0, 1, 0] or c.get('fov') != 60:
                fail('cameras.%s: up %s fov %s' % (name, c.get('up'), c.get('fov')))

    # ---- MTL / OBJ
    opath = os.path.join(base, J['mesh'])
    V, VT, VN, faces, groups_seen, mtllib = parse_obj(opath)
    mats = parse_mtl(os.path.join(base, mtllib))
    names = [g for g, _ in groups_seen]
    dup = sorted({g for g in names if names.count(g) > 1})
    if dup:
        fail('group names used more than once: %s' % dup)
    used = {f[1] for f in faces}
    for m in sorted(used):
        if m not in mats:
            fail('usemtl %s not in MTL' % m)
    textures = {}
    for m, d in mats.items():
        if 'map_Kd' in d:
            tp = os.path.join(base, d['map_Kd'][0])
            if not os.path.exists(tp):
                fail('%s: texture %s missing' % (m, tp))
                continue
            info = png_info(tp)
            if info is None or info[2] != 8 or info[3] != 2 or not info[4] or info[0] not in (256, 512) \
                    or info[0] != info[1]:
                fail('%s: texture %s is not a valid 256/512 RGB8 PNG: %r' % (m, tp, info))
            textures[d['map_Kd'][0]] = info[:2]
    for g, m, tri, tis, nis, ln in faces:
        if 'map_Kd' in mats.get(m, {}) and None in tis:
            fail('%s:%d: textured material %s without vt' % (opath, ln, m))
    bad_vn = [i for i, n in enumerate(VN) if abs(length(n) - 1.0) > 1e-4]
    if bad_vn:
        fail('%d vn not of unit length (first: %d %s)' % (len(bad_vn), bad_vn[0] + 1, VN[bad_vn[0]]))

    def is_mirror(m):
        d = mats.get(m, {})
        return d.get('illum', ['2'])[0] in ('3', '5', '8') and max(float(x) for x in d.get('Ks', ['0'])) > 0

    def is_glass(m):
        return mats.get(m, {}).get('illum', ['2'])[0] in ('4', '6', '7', '9')

    # ---- per group: degenerate, closed solids
    by_group = {}
    for f in faces:
        by_group.setdefault(f[0], []).append(f)
    ntri = len(faces)
    for g, fs in by_group.items():
        for _, _, (a, b, c), _, _, ln in fs:
            if length(cross(sub(V[b], V[a]), sub(V[c], V[a]))) < 1e-9:
                fail('%s:%d: degenerate triangle in %s' % (opath, ln, g))
    mirror_groups, solid_groups = [], []
    for g, fs in by_group.items():
        if any(is_mirror(f[1]) for f in fs):
            mirror_groups.append(g)
            if not all(is_mirror(f[1]) for f in fs):
                fail('group %s mixes mirror and non-mirror materials' % g)
            continue
        if any(is_glass(f[1]) for f in fs):
            fail('group %s: glass in this level' % g)
        edges = {}
        vol = 0.0
        for _, _, (a, b, c), _, _, _ in fs:
            for u, w in ((a, b), (b, c), (c, a)):
                e = (V[u], V[w])
                edges[e] = edges.get(e, 0) + 1
            vol += dot(V[a], cross(V[b], V[c])) / 6.0
        bad = sum(1 for (u, w), n in edges.items() if edges.get((w, u), 0) != n)
        if bad:
            fail('group %s: %d unpaired/inconsistent edges (not a closed, consistently wound surface)' % (g, bad))
        if vol <= 0:
            fail('group %s: volume %g (inside out?)' % (g, vol))
        solid_groups.append(g)

    print('triangles: %d, vertices %d, vt %d, vn %d, groups %d, materials %d used / %d defined'
          % (ntri, len(V), len(VT), len(VN), len(names), len(used), len(mats)))
    if not 15000 <= ntri <= 35000:
        fail('triangle count %d outside 15000..35000' % ntri)
    print('textures: %s' % ', '.join('%s %dx%d' % (k, w, h) for k, (w, h) in sorted(textures.items())))

    tri_pts = [(V[a], V[b], V[c]) for _, _, (a, b, c), _, _, _ in faces]
    tri_group = [f[0] for f in faces]
    group_tris = {}
    for i, g in enumerate(tri_group):
        group_tris.setdefault(g, []).append(i)
    bvh = BVH(tri_pts)

    # connected components (shared positions) of each solid group, for
    # point-in-solid tests by ray parity that survive overlapping solids
    comp_of = [None] * ntri
    for g in solid_groups:
        parent = {}

        def find(x):
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x
        for i in group_tris[g]:
            for p in tri_pts[i]:
                parent.setdefault(p, p)
        for i in group_tris[g]:
            a, b, c = tri_pts[i]
            for q in (b, c):
                ra, rq = find(a), find(q)
                if ra != rq:
                    parent[rq] = ra
        for i in group_tris[g]:
            comp_of[i] = (g, find(tri_pts[i][0]))
    PARITY_DIR = norm((0.5773, 0.5871, 0.5683))

    def inside_solids(p, groups=None):
        """Names of the solid groups (restricted to `groups`) with a closed
        component containing p."""
        cnt = {}
        for t, i in bvh.all_hits(p, PARITY_DIR):
            c = comp_of[i]
            if c is None or (groups is not None and c[0] not in groups):
                continue
            cnt[c] = cnt.get(c, 0) + 1
        return sorted({c[0] for c, n in cnt.items() if n % 2 == 1})

    # ---- mirrors
    mir_mats = {}
    for g in mirror_groups:
        ms = sorted({f[1] for f in by_group[g]})
        mir_mats[g] = ms
        if len(ms) != 1:
            fail('mirror %s uses %d materials %s' % (g, len(ms), ms))
    for g in mirror_groups:
        for m in mir_mats[g]:
            others = [h for h in mirror_groups if h != g and m in mir_mats[h]] + \
                     [h for h in solid_groups if any(f[1] == m for f in by_group[h])]
            if others:
                fail('mirror material %s of %s also used by %s' % (m, g, others))
            d = mats.get(m, {})
            kd = [float(x) for x in d.get('Kd', ['1', '1', '1'])]
            ks = [float(x) for x in d.get('Ks', ['0', '0', '0'])]
            if d.get('illum') != ['3'] or max(kd) > 0.05 or min(ks) < 0.85 or d.get('Ns') != ['1000']:
                fail('mirror material %s: illum %s Kd %s Ks %s Ns %s' % (m, d.get('illum'), kd, ks, d.get('Ns')))
    for need in ('mirror_convex', 'mirror_concave', 'mirror_wavy'):
        if need not in mirror_groups:
            fail('mirror group %s missing' % need)

    cams = {n: c for n, c in J['cameras'].items() if 'path' not in c}
    aspect = 16.0 / 9.0

    def cam_basis(c):
        eye, at = tuple(c['eye']), tuple(c['at'])
        vd = norm(sub(at, eye))
        right = norm(cross(vd, (0, 1, 0)))
        upv = cross(right, vd)
        return eye, vd, right, upv, math.tan(math.radians(c['fov'] / 2))

    def in_frustum(c, p):
        eye, vd, right, upv, th = cam_basis(c)
        rel = sub(p, eye)
        z = dot(rel, vd)
        return z > 0 and abs(dot(rel, upv)) / z < th and abs(dot(rel, right)) / z < th * aspect

    def sees_point(eye, p, g):
        """Is p (on group g) the first thing on the ray from eye?"""
        rel = sub(p, eye)
        dist = length(rel)
        h = bvh.first_hit(eye, mul(rel, 1.0 / dist), dist + 1e-3)
        return h is not None and tri_group[h[1]] == g and h[0] > dist - 2e-3

    fits = {}
    for g in sorted(mirror_groups):
        fs = by_group[g]
        verts = {}          # position -> set of vn
        vfacets = {}        # position -> [area-weighted facet normal]
        missing_vn = 0
        wrong_wind = 0
        for _, _, vis, _, nis, ln in fs:
            a, b, c = (V[i] for i in vis)
            fn = cross(sub(b, a), sub(c, a))
            fnn = norm(fn)
            for k in range(3):
                p = V[vis[k]]
                if nis[k] is None:
                    missing_vn += 1
                    continue
                n = VN[nis[k]]
                verts.setdefault(p, set()).add(n)
                vfacets.setdefault(p, []).append(fn)
                if dot(n, fnn) < 0.5:
                    wrong_wind += 1
        if missing_vn:
            fail('mirror %s: %d face corners without vn' % (g, missing_vn))
        if wrong_wind:
            fail('mirror %s: %d corners whose vn disagrees with the face winding' % (g, wrong_wind))
        multi = [p for p, ns in verts.items() if len(ns) > 1]
        if multi:
            fail('mirror %s: %d positions with more than one vn (a crease)' % (g, len(multi)))
        vn_of = {p: next(iter(ns)) for p, ns in verts.items()}
        pts = list(vn_of)
        # boundary: edges used by one triangle
        ecount = {}
        for _, _, vis, _, _, _ in fs:
            for u, w in ((0, 1), (1, 2), (2, 0)):
                e = tuple(sorted((V[vis[u]], V[vis[w]])))
                ecount[e] = ecount.get(e, 0) + 1
        bedges = [e for e, n in ecount.items() if n == 1]
        bverts = {p for e in bedges for p in e}
        interior = [p for p in pts if p not in bverts]
        # agreement with the mesh: vn within 2 degrees of the area-weighted facet normal
        worst_dev = 0.0
        for p in interior:
            s = (0.0, 0.0, 0.0)
            for fn in vfacets[p]:
                s = add(s, fn)
            dev = math.degrees(math.acos(max(-1.0, min(1.0, dot(norm(s), vn_of[p])))))
            worst_dev = max(worst_dev, dev)
        if worst_dev > 2.0:
            fail('mirror %s: vn up to %.2f deg from the mesh normal' % (g, worst_dev))
        ys = [p[1] for p in pts]
        info = 'mirror %s: %d tris, material %s, %d vertices (%d on the edge), vn vs mesh <= %.3f deg, y %.3f..%.3f' % (
            g, len(fs), mir_mats[g][0], len(pts), len(bverts), worst_dev, min(ys), max(ys))
        print(info)
        kind = g[len('mirror_'):]
        fit = {'kind': kind, 'y': (min(ys), max(ys))}
        if kind in ('convex', 'concave'):
            (cx, cz), R = circle_fit([(p[0], p[2]) for p in pts])
            rdev = max(abs(math.hypot(p[0] - cx, p[2] - cz) - R) for p in pts)
            ndev, signs = 0.0, set()
            angs = []
            for p in pts:
                rad = norm((p[0] - cx, 0.0, p[2] - cz))
                n = vn_of[p]
                s = 1 if dot(n, rad) > 0 else -1
                signs.add(s)
                ndev = max(ndev, length(sub(n, mul(rad, s))))
                angs.append(math.degrees(math.atan2(p[2] - cz, p[0] - cx)))
            u = norm((sum(p[0] - cx for p in pts), 0.0, sum(p[2] - cz for p in pts)))
            # unwrap angles about the middle direction
            am = math.degrees(math.atan2(u[2], u[0]))
            rel = [((a - am + 180) % 360) - 180 for a in angs]
            arc = max(rel) - min(rel)
            segs = len(distinct(rel, 1e-3)) - 1
            rows = len(distinct(ys, 1e-4)) - 1
            want_sign = 1 if kind == 'convex' else -1
            print('  cylinder: axis x = %.4f, z = %.4f, R = %.4f (max radial deviation %.1e), arc %.2f deg '
                  '(%.2f .. %.2f), %d segments x %d rows, vn = %s radial (max error %.1e), middle faces (%.3f, 0, %.3f)'
                  % (cx, cz, R, rdev, arc, am + min(rel), am + max(rel), segs, rows,
                     'outward' if signs == {1} else 'inward' if signs == {-1} else 'MIXED', ndev,
                     u[0] * want_sign, u[2] * want_sign))
            if rdev > 1e-4:
                fail('mirror %s is not a cylinder (radial deviation %g)' % (g, rdev))
            if signs != {want_sign}:
                fail('mirror %s: vn not all %s' % (g, 'outward' if want_sign > 0 else 'inward'))
            if ndev > 2e-4:
                fail('mirror %s: vn not the exact radial normal (error %g)' % (g, ndev))
            if any(abs(n[1]) > 1e-6 for n in vn_of.values()):
                fail('mirror %s: vn not horizontal' % g)
            h = max(ys) - min(ys)
            if kind == 'convex':
                ok = (0.8 <= R <= 1.2 and 90 <= arc <= 140 and abs(h - 2.0) < 1e-3 and abs(min(ys) - 0.3) < 1e-3
                      and segs >= 48 and rows >= 8)
            else:
                ok = (3.0 <= R <= 4.0 and 50 <= arc <= 70 and abs(h - 2.2) < 1e-3 and abs(min(ys) - 0.2) < 1e-3
                      and segs >= 64)
            if not ok:
                fail('mirror %s: geometry R %.3f arc %.1f height %.3f bottom %.3f %d x %d outside the brief'
                     % (g, R, arc, h, min(ys), segs, rows))
            fit.update(c=(cx, cz), R=R, u=u, arc=arc)
        elif kind == 'wavy':
            navg = norm(tuple(sum(vn_of[p][k] for p in pts) for k in range(3)))
            ra = norm(cross((0.0, 1.0, 0.0), navg))
            # mean plane through the four corners of the panel
            cs = [max(pts, key=lambda p: su * dot(p, ra) + sy * p[1]) for su, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
            n0 = norm(cross(sub(cs[2], cs[0]), sub(cs[3], cs[1])))
            if dot(n0, navg) < 0:
                n0 = mul(n0, -1.0)
            d0 = sum(dot(n0, q) for q in cs) / 4.0
            r = norm(cross((0.0, 1.0, 0.0), n0))
            us = [dot(p, r) for p in pts]
            disp = [dot(n0, p) - d0 for p in pts]
            width, height = max(us) - min(us), max(ys) - min(ys)
            cols, rws = len(distinct(us, 1e-4)) - 1, len(distinct(ys, 1e-4)) - 1
            # waves across: sign changes of the displacement along the row nearest mid-height
            ymid = 0.5 * (min(ys) + max(ys))
            yrow = min(distinct(ys), key=lambda y: abs(y - ymid))
            row = sorted((dot(p, r), dot(n0, p) - d0) for p in pts if abs(p[1] - yrow) < 1e-5)
            crossings = sum(1 for k in range(len(row) - 1) if row[k][1] * row[k + 1][1] < 0 or
                            (row[k + 1][1] == 0 and k + 2 < len(row) and row[k][1] * row[k + 2][1] < 0))
            amp_row = max(abs(v) for _, v in row)
            waves = (crossings + 1) / 2.0
            print('  wavy: mean plane n = (%.3f, %.3f, %.3f), n.p = %.4f; %.3f x %.3f m, y %.3f..%.3f; '
                  'displacement %.4f..%.4f m (mid row amplitude %.4f, %g waves across); %d x %d quads'
                  % (n0[0], n0[1], n0[2], d0, width, height, min(ys), max(ys), min(disp), max(disp),
                     amp_row, waves, cols, rws))
            if not (2.2 <= width <= 2.6 and 1.9 <= height <= 2.1 and 0.03 <= amp_row <= 0.06
                    and 1.5 <= waves <= 2.5 and cols >= 64 and rws >= 24):
                fail('mirror %s: geometry outside the brief' % g)
            fit.update(n=n0, d=d0)
        elif kind == 'flat':
            a, b, c = tri_pts[group_tris[g][0]]
            n0 = norm(cross(sub(b, a), sub(c, a)))
            d0 = dot(n0, a)
            dev = max(abs(dot(n0, p) - d0) for p in pts)
            print('  planar: n = (%.3f, %.3f, %.3f), n.p = %.4f, deviation %.1e' % (n0[0], n0[1], n0[2], d0, dev))
            if dev > 1e-5:
                fail('mirror %s not planar (%g)' % (g, dev))
            fit.update(n=n0, d=d0)
        fits[g] = fit

        # room side open in front of every vertex off the rim, back covered
        bl = sorted(bverts)
        offrim = [p for p in interior if all(length(sub(p, q)) >= RIM for q in bl)]
        blocked, bare = [], []
        for p in offrim:
            n = vn_of[p]
            h = bvh.first_hit(add(p, mul(n, 1e-4)), n, 0.3)
            if h is not None:
                blocked.append((p, tri_group[h[1]], h[0]))
            hb = bvh.first_hit(add(p, mul(n, -1e-4)), mul(n, -1.0), 0.3)
            if hb is None or tri_group[hb[1]] in mirror_groups:
                bare.append(p)
        if blocked:
            fail('mirror %s: %d vertices off the rim have something within 0.3 m in front (first %s: %s at %.3f)'
                 % (g, len(blocked), blocked[0][0], blocked[0][1], blocked[0][2]))
        if bare:
            fail('mirror %s: %d vertices with no diffuse surface within 0.3 m behind (first %s)' % (g, len(bare), bare[0]))
        behind = {}
        for p in pts[::7]:
            hb = bvh.first_hit(add(p, mul(vn_of[p], -1e-4)), mul(vn_of[p], -1.0), 0.3)
            if hb:
                behind[tri_group[hb[1]]] = behind.get(tri_group[hb[1]], 0) + 1
        print('  in front: %d vertices (all but those within %g m of the edge) clear for 0.3 m along vn; '
              'behind (sample): %s' % (len(offrim), RIM, ', '.join('%s (%d)' % kv for kv in sorted(behind.items()))))

        # sealed: just outside the edge, behind and in front of the sheet, and
        # just inside the edge in front of it, we are inside the frame
        fg = 'frame_' + kind
        if fg not in solid_groups:
            fail('mirror %s has no frame group %s' % (g, fg))
        else:
            unsealed = []
            for e in bedges:
                m = mul(add(e[0], e[1]), 0.5)
                n = norm(add(vn_of[e[0]], vn_of[e[1]]))
                t = norm(sub(e[1], e[0]))
                o = norm(cross(t, n))
                # o must point away from the sheet: test with the third vertex of its triangle
                third = None
                for _, _, vis, _, _, _ in fs:
                    ps = [V[i] for i in vis]
                    if e[0] in ps and e[1] in ps:
                        third = [q for q in ps if q != e[0] and q != e[1]][0]
                        break
                if dot(sub(third, m), o) > 0:
                    o = mul(o, -1.0)
                probes = [add(add(m, mul(o, 0.003)), mul(n, dd)) for dd in (-0.004, -0.001, 0.003)]
                probes.append(add(add(m, mul(o, -0.005)), mul(n, 0.004)))
                for q in probes:
                    if fg not in inside_solids(q, {fg}):
                        unsealed.append(q)
            if unsealed:
                fail('mirror %s: %d of %d edge probes not inside %s (first %s)'
                     % (g, len(unsealed), 4 * len(bedges), fg, tuple(round(c, 4) for c in unsealed[0])))
            else:
                print('  sealed: %d edge probes (behind, at and in front of the sheet) all inside %s'
                      % (4 * len(bedges), fg))

        # vn towards each camera, for every vertex that camera sees
        camlist = [c for c in MIRROR_CAMERAS.get(g, []) if c in cams]
        for cn in sorted(cams):
            if cn not in camlist and any(in_frustum(cams[cn], p) and sees_point(tuple(cams[cn]['eye']), p, g)
                                         for p in pts[::max(1, len(pts) // 40)]):
                camlist.append(cn)
        for cn in camlist:
            c = cams[cn]
            eye = tuple(c['eye'])
            own = cn in MIRROR_CAMERAS.get(g, [])
            seen, wrong, limb, worst = 0, 0, 0, 90.0
            for p in pts:
                if not in_frustum(c, p) or not sees_point(eye, p, g):
                    continue
                seen += 1
                s = dot(vn_of[p], norm(sub(eye, p)))
                worst = min(worst, math.degrees(math.asin(max(-1.0, min(1.0, s)))))
                if s <= 0:
                    if not own and s > -math.sin(math.radians(LIMB_DEG)):
                        limb += 1
                    else:
                        wrong += 1
            print('  camera %-8s (%s) sees %5d of %d vertices: vn towards the eye for %d%s; '
                  'smallest angle between the eye ray and the surface %.2f deg'
                  % (cn, 'own' if own else 'other', seen, len(pts), seen - wrong - limb,
                     ', %d limb vertices <= %g deg past tangent' % (limb, LIMB_DEG) if limb else '', worst))
            if wrong:
                fail('mirror %s: %d vertices seen by camera %s have vn pointing away from it' % (g, wrong, cn))
            if cn in MIRROR_CAMERAS.get(g, []) and seen == 0:
                fail('mirror %s: camera %s sees none of its vertices' % (g, cn))

    # ---- cameras, spawn, lights
    grid = Grid(tri_pts)
    floorish = lambda g: g.startswith(('floor_', 'threshold_'))

    def check_eye(label, eye, clearance=0.3):
        down = bvh.first_hit(eye, (0, -1, 0))
        upw = bvh.first_hit(eye, (0, 1, 0))
        dg = tri_group[down[1]] if down else None
        ug = tri_group[upw[1]] if upw else None
        if not down or not floorish(dg):
            fail('%s: eye %s: below it is %s, not a floor' % (label, eye, dg))
        if not upw or not ug.startswith(('ceiling_', 'lamp_')):
            fail('%s: eye %s: above it is %s, not a ceiling' % (label, eye, ug))
        inside = inside_solids(eye)
        if inside:
            fail('%s: eye %s inside %s' % (label, eye, inside))
        dist, arg = grid.min_dist(eye, 5.0)
        near = tri_group[arg] if arg is not None else '-'
        if dist < clearance:
            fail('%s: %s only %.3f m from %s' % (label, eye, dist, near))
        return dist, near, dg

    sp = J['spawn']
    d, near, dg = check_eye('spawn', tuple(sp['eye']))
    yaw = math.radians(sp['yaw_deg'])
    fwd = (-math.sin(yaw), 0.0, -math.cos(yaw))
    hit = bvh.first_hit(tuple(sp['eye']), fwd)
    print('spawn eye %s yaw %g: clearance %.2f m (%s), floor %s; looks at %s'
          % (sp['eye'], sp['yaw_deg'], d, near, dg, tri_group[hit[1]] if hit else '-'))
    if dg != 'floor_entrance':
        fail('spawn not in the entrance room (floor %s)' % dg)
    for i, L in enumerate(J['lights']):
        d, near, dg = check_eye('lights[%d]' % i, tuple(L['position']), 0.2)
        print('light %d at %s, intensity %g: clearance %.2f m (%s), room %s'
              % (i, L['position'], L['intensity'], d, near, dg))

    for name, c in sorted(cams.items()):
        eye, vd, right, upv, th = cam_basis(c)
        d, near, dg = check_eye('cameras.' + name, eye)
        hit = bvh.first_hit(eye, vd)
        hg = tri_group[hit[1]] if hit else '-'
        # coverage: a 64 x 36 grid of pixel rays
        cover = {}
        NX, NY = 64, 36
        for j in range(NY):
            for i in range(NX):
                sx = ((i + 0.5) / NX * 2 - 1) * th * aspect
                sy = (1 - (j + 0.5) / NY * 2) * th
                dirn = norm(add(vd, add(mul(right, sx), mul(upv, sy))))
                h = bvh.first_hit(eye, dirn)
                if h and tri_group[h[1]] in mirror_groups:
                    cover[tri_group[h[1]]] = cover.get(tri_group[h[1]], 0) + 1
        cov = ', '.join('%s %.0f%%' % (g, 100.0 * n / (NX * NY)) for g, n in sorted(cover.items()))
        extra = ''
        if hit and hg in mirror_groups:
            p = add(eye, mul(vd, hit[0]))
            f = fits.get(hg, {})
            if 'c' in f:
                n = norm((p[0] - f['c'][0], 0.0, p[2] - f['c'][1]))
            else:
                n = f['n']
            extra = ' (%.1f deg from its surface at the hit, %.1f from its normal, %.2f m away)' % (
                math.degrees(math.asin(min(1.0, abs(dot(vd, n))))),
                math.degrees(math.acos(min(1.0, abs(dot(vd, n))))), hit[0])
        print('camera %-8s eye %s at %s: clearance %.2f m (%s), floor %s; centre ray hits %s%s; mirrors in view: %s'
              % (name, list(eye), c['at'], d, near, dg, hg, extra, cov or '-'))
        if name in CAMERA_TARGET and hg != CAMERA_TARGET[name]:
            fail('camera %s looks at %s, not %s' % (name, hg, CAMERA_TARGET[name]))
        if name == 'convex' and cover.get('mirror_convex', 0) < 0.15 * NX * NY:
            fail('camera convex: the convex mirror fills only %.0f%% of the view'
                 % (100.0 * cover.get('mirror_convex', 0) / (NX * NY)))
        if name == 'grazing' and hit and hg in fits:
            n = fits[hg].get('n')
            if n is None:
                p = add(eye, mul(vd, hit[0]))
                n = norm((p[0] - fits[hg]['c'][0], 0.0, p[2] - fits[hg]['c'][1]))
            ang = math.degrees(math.asin(min(1.0, abs(dot(vd, n)))))
            if not 10.0 <= ang <= 15.0:
                fail('grazing camera at %.1f deg from the mirror surface' % ang)
        if name == 'entrance':
            if dg != 'floor_entrance':
                fail('camera entrance not in the entrance room (%s)' % dg)
            if not hit or hit[0] < 4.0:
                fail('camera entrance does not look through the doorway (hits %s at %.2f m)'
                     % (hg, hit[0] if hit else -1))
        if name == 'wavy' and hit and not 1.7 <= hit[0] <= 2.4:
            fail('camera wavy %.2f m from the mirror' % hit[0])

    # ---- the concave mirror's focal line
    f = fits.get('mirror_concave')
    if f and 'c' in f:
        cx, cz = f['c']
        R, u = f['R'], f['u']
        apex = (cx + R * u[0], cz + R * u[2])
        focus = (cx + 0.5 * R * u[0], cz + 0.5 * R * u[2])
        near_line = (9.0, None, None)
        others = [i for i, g in enumerate(tri_group) if not (floorish(g) or g.startswith('ceiling_'))]
        ogrid = Grid([tri_pts[i] for i in others])
        for k in range(31):
            y = 0.1 * k + 0.05
            dd, arg = ogrid.min_dist((focus[0], y, focus[1]), 1.5)
            if dd < near_line[0]:
                near_line = (dd, y, tri_group[others[arg]] if arg is not None else None)
        print('concave focal line: x = %.4f, z = %.4f (R/2 = %.3f m from the apex (%.4f, %.4f) on the axis); '
              'nearest non-floor/ceiling surface: %s'
              % (focus[0], focus[1], R / 2, apex[0], apex[1],
                 'none within 1.5 m' if near_line[2] is None else
                 '%.2f m (%s at y %.2f)' % (near_line[0], near_line[2], near_line[1])))
        if near_line[0] < 1.0:
            fail('the focal line is only %.2f m from %s' % (near_line[0], near_line[2]))
        down = bvh.first_hit((focus[0], 1.0, focus[1]), (0, -1, 0))
        if not down or not floorish(tri_group[down[1]]):
            fail('the focal line does not stand on the floor')
        if 'focus' in cams:
            e = cams['focus']['eye']
            err = math.hypot(e[0] - focus[0], e[2] - focus[1])
            print('camera focus: %.4f m from the focal line, eye height %g' % (err, e[1]))
            if err > 1e-3 or abs(e[1] - 1.7) > 1e-9:
                fail('camera focus not on the focal line at 1.7 m (%.4f m off)' % err)
        if 'concave' in cams:
            e = cams['concave']['eye']
            rel = (e[0] - apex[0], e[2] - apex[1])
            along = -(rel[0] * u[0] + rel[1] * u[2])
            off = abs(rel[0] * u[2] - rel[1] * u[0])
            print('camera concave: %.3f m from the apex along the axis (%.2f R), %.3f m off it'
                  % (along, along / R, off))
            if off > 0.05 or not 1.35 <= along / R <= 1.65:
                fail('camera concave not on the axis at about 1.5 R')

    # ---- tour path, walked by the player cylinder (r 0.25, up to 1.9 m)
    obstacles = [i for i, g in enumerate(tri_group) if not floorish(g)]
    ogrid = Grid([tri_pts[i] for i in obstacles])
    for name, c in J['cameras'].items():
        if 'path' not in c:
            continue
        path = c['path']
        worst = (0.3, None, 'nothing within 0.3 m')
        for k, pt in enumerate(path):
            check_eye('cameras.%s.path[%d]' % (name, k), tuple(pt['eye']))
        for k in range(len(path) - 1):
            a, b = path[k]['eye'], path[k + 1]['eye']
            L = length(sub(tuple(b), tuple(a)))
            n = max(1, int(L / 0.05))
            for s in range(n + 1):
                fr = s / n
                x = a[0] + (b[0] - a[0]) * fr
                z = a[2] + (b[2] - a[2]) * fr
                for y in (0.1, 0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9):
                    dd, arg = ogrid.min_dist((x, y, z), 0.3)
                    if dd < worst[0]:
                        worst = (dd, (round(x, 2), y, round(z, 2)), tri_group[obstacles[arg]])
                    if dd < 0.25:
                        fail('cameras.%s: segment %d->%d: player at (%.2f, %.2f) hits %s (%.3f m at y %.1f)'
                             % (name, k, k + 1, x, z, tri_group[obstacles[arg]], dd, y))
                        break
        walked = sum(length(sub(tuple(path[k + 1]['eye']), tuple(path[k]['eye']))) for k in range(len(path) - 1))
        if worst[1] is None:
            print('tour %s: %d points, %.1f m walked, player cylinder never within 0.3 m of anything'
                  % (name, len(path), walked))
        else:
            print('tour %s: %d points, %.1f m walked, tightest clearance %.2f m at %s (%s)'
                  % (name, len(path), walked, worst[0], worst[1], worst[2]))

    print('lights: %d; mirrors: %s' % (len(J['lights']), ', '.join(
        '%s (%s)' % (g, 'planar' if g.endswith('_flat') else 'curved') for g in sorted(mirror_groups))))
    print('%s: %d failure(s)' % ('OK' if not FAIL else 'FAILED', len(FAIL)))
    return 1 if FAIL else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
