#!/usr/bin/env python3
"""Sanity checks for a Mirage level (JSON + OBJ/MTL), standard library only.

    python3 tools/check_obj.py [levels/gallery/gallery.json]

Checks: JSON keys and camera/mover shapes; OBJ numbers (finite, at most 5
decimals), indices in range, triangle count, no degenerate triangles,
unique group names, every usemtl defined, only standard MTL keys, textures
present and 8-bit RGB PNGs; every non-mirror group a closed, consistently
wound (counter-clockwise from outside, positive volume) surface; mirror
groups exactly planar (1e-5) and sealed by their frames; camera eyes and the
spawn inside the floor plan (floor below, ceiling above), outside every
solid and at least 0.3 m from every surface; the tour path walkable by the
player cylinder (r 0.25 m); the door mover touching nothing over its range.
Prints a report; exit status 1 when a check fails.
"""
import json
import math
import os
import sys
from checkkit import (FAIL, fail, sub, add, mul, dot, cross, length, norm, parse_mtl, parse_obj,
                      png_info, ray_tri, Grid)


# ---------------------------------------------------------------- geometry


def seg_tri(p, q, a, b, c, eps=1e-7):
    """Does the segment pq cross the interior of triangle abc?"""
    d = sub(q, p)
    e1, e2 = sub(b, a), sub(c, a)
    h = cross(d, e2)
    det = dot(e1, h)
    if abs(det) < 1e-14:
        return False
    inv = 1.0 / det
    s = sub(p, a)
    u = dot(s, h) * inv
    if u < eps or u > 1 - eps:
        return False
    qq = cross(s, e1)
    v = dot(d, qq) * inv
    if v < eps or u + v > 1 - eps:
        return False
    t = dot(e2, qq) * inv
    return eps < t < 1 - eps


# ---------------------------------------------------------------- main


def main(argv):
    jpath = argv[1] if len(argv) > 1 else os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'levels', 'gallery', 'gallery.json')
    base = os.path.dirname(jpath)
    J = json.load(open(jpath))
    print('level %s' % jpath)

    # ---- JSON shape
    want = {'name', 'mesh', 'spawn', 'ambient', 'background', 'lights', 'cameras', 'movers', 'render'}
    if set(J) != want:
        fail('JSON keys %s, expected %s' % (sorted(J), sorted(want)))
    if set(J['spawn']) != {'eye', 'yaw_deg', 'pitch_deg'}:
        fail('spawn keys %s' % sorted(J['spawn']))
    for i, L in enumerate(J['lights']):
        if set(L) != {'position', 'color', 'intensity'} or len(L['position']) != 3 or len(L['color']) != 3:
            fail('lights[%d] shape' % i)
    for need in ('corridor', 'grazing', 'hall', 'door', 'tour'):
        if need not in J['cameras']:
            fail('camera %s missing' % need)
    for name, c in J['cameras'].items():
        if 'path' in c:
            if set(c) - {'fov', 'path', 'seconds_per_point'}:
                fail('cameras.%s keys %s' % (name, sorted(c)))
            if not 5 <= len(c['path']) <= 8:
                fail('cameras.%s: %d path points' % (name, len(c['path'])))
            for k, pt in enumerate(c['path']):
                if set(pt) != {'eye', 'at'}:
                    fail('cameras.%s.path[%d] keys' % (name, k))
                if abs(pt['eye'][1] - 1.7) > 1e-9:
                    fail('cameras.%s.path[%d] eye height %g' % (name, k, pt['eye'][1]))
        elif set(c) != {'eye', 'at', 'up', 'fov'}:
            fail('cameras.%s keys %s' % (name, sorted(c)))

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
    for f in faces:
        if 'map_Kd' in mats.get(f.mat, {}) and f.t[0] is None:
            fail('%s:%d: textured material %s without vt' % (opath, f.line, f.mat))

    def is_mirror(m):
        d = mats.get(m, {})
        return d.get('illum', ['2'])[0] in ('3', '5', '8') and max(float(x) for x in d.get('Ks', ['0'])) > 0

    def is_glass(m):
        return mats.get(m, {}).get('illum', ['2'])[0] in ('4', '6', '7', '9')

    # ---- per group
    by_group = {}
    for f in faces:
        by_group.setdefault(f[0], []).append(f)
    ntri = len(faces)
    degenerate = 0
    for g, fs in by_group.items():
        for _, _, (a, b, c), _, _, ln in fs:
            if length(cross(sub(V[b], V[a]), sub(V[c], V[a]))) < 1e-9:
                degenerate += 1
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
        # closed and consistently wound: every directed edge has its reverse
        key = lambda i: V[i]
        edges = {}
        vol = 0.0
        for _, _, (a, b, c), _, _, _ in fs:
            for u, w in ((a, b), (b, c), (c, a)):
                e = (key(u), key(w))
                edges[e] = edges.get(e, 0) + 1
            vol += dot(V[a], cross(V[b], V[c])) / 6.0
        bad = 0
        for (u, w), n in edges.items():
            if edges.get((w, u), 0) != n:
                bad += 1
        if bad:
            fail('group %s: %d unpaired/inconsistent edges (not a closed, consistently wound surface)' % (g, bad))
        if vol <= 0:
            fail('group %s: volume %g (inside out?)' % (g, vol))
        solid_groups.append(g)

    print('triangles: %d (%d faces lines), vertices %d, vt %d, vn %d, groups %d, materials %d used / %d defined'
          % (ntri, len({f[5] for f in faces}), len(V), len(VT), len(VN), len(names), len(used), len(mats)))
    if not 22000 <= ntri <= 32000:
        fail('triangle count %d outside 22000..32000' % ntri)
    print('textures: %s' % ', '.join('%s %dx%d' % (k, w, h) for k, (w, h) in sorted(textures.items())))

    # ---- mirrors
    tri_pts = [(V[a], V[b], V[c]) for _, _, (a, b, c), _, _, _ in faces]
    tri_group = [f[0] for f in faces]
    group_tris = {}
    for i, g in enumerate(tri_group):
        group_tris.setdefault(g, []).append(i)

    def inside_group(p, g):
        d = norm((0.5773, 0.5871, 0.5683))
        hits = 0
        for i in group_tris[g]:
            if ray_tri(p, d, *tri_pts[i]) is not None:
                hits += 1
        return hits % 2 == 1

    mirror_planes = {}
    for g in sorted(mirror_groups):
        idx = group_tris[g]
        a, b, c = tri_pts[idx[0]]
        n = norm(cross(sub(b, a), sub(c, a)))
        d0 = dot(n, a)
        pts = {p for i in idx for p in tri_pts[i]}
        dev = max(abs(dot(n, p) - d0) for p in pts)
        if dev > 1e-5:
            fail('mirror %s not planar: deviation %g' % (g, dev))
        xs = [p[0] for p in pts]; ys = [p[1] for p in pts]; zs = [p[2] for p in pts]
        mirror_planes[g] = (n, d0, pts)
        print('mirror %-28s %d tris, material %s, plane n=(%g,%g,%g) d=%g, x %g..%g y %g..%g z %g..%g, dev %g'
              % (g, len(idx), faces[idx[0]][1], n[0], n[1], n[2], d0, min(xs), max(xs), min(ys), max(ys),
                 min(zs), max(zs), dev))
        # sealed: points just outside the glass edge, between the glass and
        # the wall, and just in front of the glass edge lie inside the frame
        fg = 'frame_' + g[len('mirror_'):]
        if fg not in group_tris:
            fail('mirror %s has no frame group %s' % (g, fg))
            continue
        # in-plane axes
        up = (0.0, 1.0, 0.0)
        r = norm(cross(up, n))
        cen = (sum(xs) / len(xs), sum(ys) / len(ys), sum(zs) / len(zs))
        us = [dot(sub(p, cen), r) for p in pts]
        vs = [dot(sub(p, cen), up) for p in pts]
        u0, u1, v0, v1 = min(us), max(us), min(vs), max(vs)
        unsealed = 0
        for k in range(9):
            f = (k + 0.5) / 9
            for (uu, vv) in ((u0 - 0.003, v0 + f * (v1 - v0)), (u1 + 0.003, v0 + f * (v1 - v0)),
                             (u0 + f * (u1 - u0), v0 - 0.003), (u0 + f * (u1 - u0), v1 + 0.003),
                             (u0 + 0.003, v0 + f * (v1 - v0)), (u0 + f * (u1 - u0), v1 - 0.003)):
                for depth in (-0.019, -0.01, -0.001, 0.005):     # behind the glass ... in front of it
                    p = add(add(cen, add(mul(r, uu), mul(up, vv))), mul(n, depth))
                    if not inside_group(p, fg):
                        unsealed += 1
        if unsealed:
            fail('mirror %s: %d probe points around its edge not covered by %s' % (g, unsealed, fg))
    # facing pairs
    gl = sorted(mirror_planes)
    for i in range(len(gl)):
        for j in range(i + 1, len(gl)):
            ni, nj = mirror_planes[gl[i]][0], mirror_planes[gl[j]][0]
            if dot(ni, nj) < -0.999999:
                di, dj = mirror_planes[gl[i]][1], mirror_planes[gl[j]][1]
                r = norm(cross((0.0, 1.0, 0.0), ni))
                pi, pj = mirror_planes[gl[i]][2], mirror_planes[gl[j]][2]
                ri = (min(dot(p, r) for p in pi), max(dot(p, r) for p in pi))
                rj = (min(dot(p, r) for p in pj), max(dot(p, r) for p in pj))
                yi = (min(p[1] for p in pi), max(p[1] for p in pi))
                yj = (min(p[1] for p in pj), max(p[1] for p in pj))
                # facing: each in front of the other, and overlapping seen along the normal
                front = dot(ni, next(iter(pj))) > di and dot(nj, next(iter(pi))) > dj
                if front and ri[0] < rj[1] and rj[0] < ri[1] and yi[0] < yj[1] and yj[0] < yi[1]:
                    print('facing pair: %s and %s, parallel, %.3f m apart' % (gl[i], gl[j], abs(di + dj)))

    # ---- cameras and spawn
    grid = Grid(tri_pts)
    floorish = lambda g: g.startswith(('floor_', 'threshold_'))

    def first_hit(o, d, pred=None):
        best = None
        for i, (a, b, c) in enumerate(tri_pts):
            if pred and not pred(tri_group[i]):
                continue
            t = ray_tri(o, d, a, b, c)
            if t is not None and (best is None or t < best[0]):
                best = (t, i)
        return best

    def check_eye(label, eye):
        down = first_hit(eye, (0, -1, 0))
        upw = first_hit(eye, (0, 1, 0))
        dg = tri_group[down[1]] if down else None
        ug = tri_group[upw[1]] if upw else None
        if not down or not (floorish(dg) or dg.startswith('rug_')):
            fail('%s: eye %s: below it is %s, not a floor' % (label, eye, dg))
        if not upw or not ug.startswith(('ceiling_', 'lamp_')):
            fail('%s: eye %s: above it is %s, not a ceiling' % (label, eye, ug))
        inside = [g for g in solid_groups if inside_group(eye, g)]
        if inside:
            fail('%s: eye %s inside %s' % (label, eye, inside))
        dist, arg = grid.min_dist(eye, 5.0)
        near = tri_group[arg] if arg is not None else '-'
        if dist < 0.3:
            fail('%s: eye %s only %.3f m from %s' % (label, eye, dist, near))
        return dist, near, dg

    sp = J['spawn']
    d, near, dg = check_eye('spawn', tuple(sp['eye']))
    yaw = math.radians(sp['yaw_deg'])
    fwd = (-math.sin(yaw), 0.0, -math.cos(yaw))
    hit = first_hit(tuple(sp['eye']), fwd)
    print('spawn eye %s yaw %g: nearest surface %.2f m (%s); looks at %s'
          % (sp['eye'], sp['yaw_deg'], d, near, tri_group[hit[1]] if hit else '-'))
    fovy = 60.0
    aspect = 16.0 / 9.0

    for name, c in J['cameras'].items():
        if 'path' in c:
            continue
        eye, at = tuple(c['eye']), tuple(c['at'])
        d, near, dg = check_eye('cameras.' + name, eye)
        vd = norm(sub(at, eye))
        hit = first_hit(eye, vd)
        hg = tri_group[hit[1]] if hit else '-'
        extra = ''
        if hg in mirror_planes:
            n = mirror_planes[hg][0]
            extra = ', view %.1f deg from the mirror surface (%.1f from its normal)' % (
                math.degrees(math.asin(abs(dot(vd, n)))), math.degrees(math.acos(abs(dot(vd, n)))))
        # which mirrors / the door are seen: some sample point of the group
        # (centroids of its triangles) inside the 16:9 frustum and unoccluded
        vis = []
        right = norm(cross(vd, (0, 1, 0)))
        upv = cross(right, vd)
        th = math.tan(math.radians(c['fov'] / 2))
        for g in sorted(list(mirror_planes) + [m['object'] for m in J['movers']]):
            seen = 0
            for i in group_tris[g][::max(1, len(group_tris[g]) // 24)]:
                ctr = mul(add(add(tri_pts[i][0], tri_pts[i][1]), tri_pts[i][2]), 1.0 / 3.0)
                rel = sub(ctr, eye)
                z = dot(rel, vd)
                if z > 0 and abs(dot(rel, upv)) / z < th and abs(dot(rel, right)) / z < th * aspect:
                    h = first_hit(eye, norm(rel))
                    if h and tri_group[h[1]] == g:
                        seen += 1
            if seen:
                vis.append(g)
        print('camera %-9s eye %s at %s: clearance %.2f m (%s), floor %s; looks at %s%s; seen (unoccluded): %s'
              % (name, list(eye), list(at), d, near, dg, hg, extra, ', '.join(vis)))
        if name == 'grazing':
            if hg not in mirror_planes:
                fail('grazing camera does not look at a mirror (%s)' % hg)
            else:
                ang = math.degrees(math.asin(abs(dot(vd, mirror_planes[hg][0]))))
                if not 10.0 <= ang <= 15.0:
                    fail('grazing camera at %.1f deg from the mirror surface' % ang)
        if name == 'corridor' and not hg.startswith('mirror_corridor'):
            fail('corridor camera looks at %s' % hg)
        if name == 'door' and ('door' not in vis or not any(v.startswith('mirror_') for v in vis)):
            fail('door camera does not see the door and a mirror')
        if name == 'hall' and not any(v.startswith('mirror_') for v in vis):
            fail('hall camera sees no mirror')

    # ---- tour path, walked by the player cylinder (r 0.25, up to 1.9 m)
    obstacles = [i for i, g in enumerate(tri_group) if not (floorish(g) or g.startswith('rug_'))]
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
                f = s / n
                x = a[0] + (b[0] - a[0]) * f
                z = a[2] + (b[2] - a[2]) * f
                for y in (0.1, 0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9):
                    dd, arg = ogrid.min_dist((x, y, z), 0.3)
                    if dd < worst[0]:
                        worst = (dd, (round(x, 2), y, round(z, 2)), tri_group[obstacles[arg]] if arg is not None else None)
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

    # ---- movers: the rotating ones must not cut other geometry
    for mv in J['movers']:
        g = mv['object']
        if g not in group_tris:
            fail('mover names unknown group %s' % g)
            continue
        if 'rotate' not in mv:
            continue
        rot = mv['rotate']
        piv = tuple(rot['pivot'])
        ax = norm(tuple(rot['axis']))
        lo, hi = rot['range_deg']
        mine = group_tris[g]
        others = [i for i, gg in enumerate(tri_group) if gg != g]
        other_grid = Grid([tri_pts[i] for i in others], 0.5)
        pts0 = sorted({p for i in mine for p in tri_pts[i]})
        edges0 = {tuple(sorted((tri_pts[i][u], tri_pts[i][(u + 1) % 3]))) for i in mine for u in range(3)}
        worst = (9.0, None, None)
        for sign in (1, -1):          # both senses: the engine's sign convention must not matter
            for step in range(0, 19):
                ang = math.radians(sign * (lo + (hi - lo) * step / 18.0))
                cs, sn = math.cos(ang), math.sin(ang)

                def R(p):   # Rodrigues about ax through piv
                    v = sub(p, piv)
                    return add(piv, add(add(mul(v, cs), mul(cross(ax, v), sn)), mul(ax, dot(ax, v) * (1 - cs))))
                for p in pts0:
                    q = R(p)
                    dd, arg = other_grid.min_dist(q, 0.05)
                    if dd < worst[0]:
                        worst = (dd, round(math.degrees(ang)), tri_group[others[arg]] if arg is not None else None)
                for e in edges0:
                    p, q = R(e[0]), R(e[1])
                    mid = mul(add(p, q), 0.5)
                    rr = length(sub(p, q)) / 2 + 0.01
                    for i in other_grid.near(mid, rr):
                        a, b, c = tri_pts[others[i]]
                        if seg_tri(p, q, a, b, c):
                            fail('mover %s at %g deg: edge cuts %s' % (g, math.degrees(ang), tri_group[others[i]]))
                            break
        print('mover %s: rotate about %s axis %s over %s deg (both senses checked): closest approach %.3f m at %s deg (%s)'
              % (g, list(piv), rot['axis'], rot['range_deg'], worst[0], worst[1], worst[2]))

    print('lights: %d' % len(J['lights']))
    print('%s: %d failure(s)' % ('OK' if not FAIL else 'FAILED', len(FAIL)))
    return 1 if FAIL else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
