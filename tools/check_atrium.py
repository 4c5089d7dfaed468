#!/usr/bin/env python3
"""Sanity checks for the level levels/atrium/ (written by tools/gen_atrium.py),
standard library only.

    python3 tools/check_atrium.py [levels/atrium/atrium.json]

Checks: JSON keys (DESIGN section 2) and camera shapes; OBJ numbers, indices
in range, triangle count (15,000 .. 35,000), no degenerate triangles, unique
group names, every usemtl defined, only standard MTL keys, textures present
and 8-bit RGB PNGs; every solid group closed and consistently wound
(positive volume); the glass: each object its own group with its own
material, the pane and the sphere watertight (every edge shared by exactly
two faces) with outward winding, their vn unit and outward (the sphere's
analytic), the water one horizontal plane facing up covering exactly the
basin's inner opening, the sphere 1 mm above its pedestal; mirrors planar
(or, for the convex one, smooth vn towards the room) and sealed by their
frames; camera eyes and the spawn inside the building, outside every solid
and at least 0.3 m from every surface, each camera looking at its subject
(what its centre ray hits, at what angle, how much of the frame it fills); a
mirror seen through the glass wall; a mirror that shows the glass; the tour
walkable by the player cylinder (r 0.25 m); lights. Prints a report; exit
status 1 when a check fails.

The ray casts treat every surface as opaque unless told to pass through the
glass (straight on, no bending): good enough to tell what a camera frames.
"""
import json
import math
import os
import sys
from checkkit import (FAIL, fail, sub, add, mul, dot, cross, length, norm, parse_mtl, parse_obj,
                      png_info, ray_tri, closest_on_tri, Grid)


def reflect(d, n):
    return sub(d, mul(n, 2 * dot(d, n)))


# ---------------------------------------------------------------- geometry


def ray_box(o, d, lo, hi):
    t0, t1 = 0.0, 1e30
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if o[k] < lo[k] or o[k] > hi[k]:
                return False
            continue
        a = (lo[k] - o[k]) / d[k]
        b = (hi[k] - o[k]) / d[k]
        if a > b:
            a, b = b, a
        t0, t1 = max(t0, a), min(t1, b)
        if t0 > t1:
            return False
    return True


# ---------------------------------------------------------------- main

REQUIRED_CAMERAS = ('glass_wall', 'glass_grazing', 'sphere', 'water', 'water_grazing',
                    'mirror_glass', 'atrium', 'tour')
GLASS_GROUPS = ('glass_wall', 'glass_sphere', 'water')
GLASS_VOLUMES = ('glass_wall', 'glass_sphere')


def main(argv):
    jpath = argv[1] if len(argv) > 1 else os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'levels', 'atrium', 'atrium.json')
    base = os.path.dirname(jpath)
    J = json.load(open(jpath))
    print('level %s' % jpath)

    # ---- JSON shape (DESIGN section 2)
    allowed = {'name', 'mesh', 'spawn', 'ambient', 'background', 'lights', 'cameras', 'movers', 'render'}
    if set(J) - allowed or 'mesh' not in J:
        fail('JSON keys %s, allowed %s' % (sorted(J), sorted(allowed)))
    if set(J.get('spawn', {})) != {'eye', 'yaw_deg', 'pitch_deg'}:
        fail('spawn keys %s' % sorted(J.get('spawn', {})))
    for i, L in enumerate(J['lights']):
        if set(L) != {'position', 'color', 'intensity'} or len(L['position']) != 3 or len(L['color']) != 3:
            fail('lights[%d] shape' % i)
    for need in REQUIRED_CAMERAS:
        if need not in J['cameras']:
            fail('camera %s missing' % need)
    for name, c in J['cameras'].items():
        if 'path' in c:
            if set(c) - {'fov', 'path', 'seconds_per_point'}:
                fail('cameras.%s keys %s' % (name, sorted(c)))
            if not 5 <= len(c['path']) <= 8:
                fail('cameras.%s: %d path points' % (name, len(c['path'])))
            if c.get('seconds_per_point') != 2:
                fail('cameras.%s: seconds_per_point %r' % (name, c.get('seconds_per_point')))
            for k, pt in enumerate(c['path']):
                if set(pt) != {'eye', 'at'}:
                    fail('cameras.%s.path[%d] keys' % (name, k))
                if abs(pt['eye'][1] - 1.7) > 1e-9:
                    fail('cameras.%s.path[%d] eye height %g' % (name, k, pt['eye'][1]))
        else:
            if set(c) != {'eye', 'at', 'up', 'fov'}:
                fail('cameras.%s keys %s' % (name, sorted(c)))
            if c.get('up') != [0, 1, 0] or c.get('fov') != 60:
                fail('cameras.%s: up %r fov %r (want [0,1,0], 60)' % (name, c.get('up'), c.get('fov')))
    if J.get('render') != {'max_depth': 4}:
        fail('render %r (want {"max_depth": 4})' % J.get('render'))

    # ---- MTL / OBJ
    opath = os.path.join(base, J['mesh'])
    V, VT, VN, faces, groups_seen, mtllib = parse_obj(opath, triangles_only=True)
    mats = parse_mtl(os.path.join(base, mtllib))
    names = [g for g, _ in groups_seen]
    dup = sorted({g for g in names if names.count(g) > 1})
    if dup:
        fail('group names used more than once: %s' % dup)
    used = {f.mat for f in faces}
    for m in sorted(used, key=str):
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
    for i, n in enumerate(VN):
        if abs(length(n) - 1.0) > 2e-5:
            fail('vn %d not unit: |n| = %.6f' % (i + 1, length(n)))

    def illum(m):
        return mats.get(m, {}).get('illum', ['2'])[0]

    def is_mirror(m):
        d = mats.get(m, {})
        return illum(m) in ('3', '5', '8') and max(float(x) for x in d.get('Ks', ['0'])) > 0

    def is_glass(m):
        return illum(m) in ('4', '6', '7', '9')

    def textured(m):
        return 'map_Kd' in mats.get(m, {})

    # ---- per group
    by_group = {}
    for f in faces:
        by_group.setdefault(f.group, []).append(f)
    ntri = len(faces)
    for f in faces:
        a, b, c = f.v
        if length(cross(sub(V[b], V[a]), sub(V[c], V[a]))) < 1e-9:
            fail('%s:%d: degenerate triangle in %s' % (opath, f.line, f.group))

    def facet_n(f):
        a, b, c = f.v
        return norm(cross(sub(V[b], V[a]), sub(V[c], V[a])))

    def closed_report(g, fs):
        """(directed edges without their reverse, undirected edges not shared
        by exactly two faces, signed volume)"""
        edges, und = {}, {}
        vol = 0.0
        for f in fs:
            a, b, c = f.v
            for u, w in ((a, b), (b, c), (c, a)):
                e = (V[u], V[w])
                edges[e] = edges.get(e, 0) + 1
                k = (min(V[u], V[w]), max(V[u], V[w]))
                und[k] = und.get(k, 0) + 1
            vol += dot(V[a], cross(V[b], V[c])) / 6.0
        bad = sum(1 for (u, w), n in edges.items() if edges.get((w, u), 0) != n)
        nonman = sum(1 for n in und.values() if n != 2)
        return bad, nonman, vol

    mirror_groups, solid_groups, glass_groups = [], [], []
    mat_groups = {}
    for g, fs in by_group.items():
        for f in fs:
            mat_groups.setdefault(f.mat, set()).add(g)
    for g, fs in by_group.items():
        if any(is_mirror(f.mat) for f in fs):
            mirror_groups.append(g)
            if not all(is_mirror(f.mat) for f in fs):
                fail('group %s mixes mirror and non-mirror materials' % g)
            continue
        if any(is_glass(f.mat) for f in fs):
            glass_groups.append(g)
            gm = {f.mat for f in fs}
            if len(gm) != 1 or not all(is_glass(f.mat) for f in fs):
                fail('glass group %s: materials %s (want one glass material)' % (g, sorted(gm)))
            for m in gm:
                if mat_groups[m] != {g}:
                    fail('glass material %s used by groups %s (want only %s)' % (m, sorted(mat_groups[m]), g))
            if g == 'water':
                continue
        bad, nonman, vol = closed_report(g, fs)
        if bad:
            fail('group %s: %d unpaired/inconsistent edges (not a closed, consistently wound surface)' % (g, bad))
        if vol <= 0:
            fail('group %s: volume %g (inside out?)' % (g, vol))
        solid_groups.append(g)
    for g in GLASS_GROUPS:
        if g not in glass_groups:
            fail('glass group %s missing' % g)
    if sorted(glass_groups) != sorted(GLASS_GROUPS):
        fail('glass groups %s, expected %s' % (sorted(glass_groups), sorted(GLASS_GROUPS)))

    print('triangles: %d, vertices %d, vt %d, vn %d, groups %d, materials %d used / %d defined'
          % (ntri, len(V), len(VT), len(VN), len(names), len(used), len(mats)))
    if not 15000 <= ntri <= 35000:
        fail('triangle count %d outside 15000..35000' % ntri)
    print('textures: %s' % ', '.join('%s %dx%d' % (k, w, h) for k, (w, h) in sorted(textures.items())))

    tri_pts = [(V[f.v[0]], V[f.v[1]], V[f.v[2]]) for f in faces]
    tri_group = [f.group for f in faces]
    group_tris = {}
    for i, g in enumerate(tri_group):
        group_tris.setdefault(g, []).append(i)
    gbox = {}
    for g, idx in group_tris.items():
        pts = [p for i in idx for p in tri_pts[i]]
        gbox[g] = (tuple(min(p[k] for p in pts) - 1e-6 for k in range(3)),
                   tuple(max(p[k] for p in pts) + 1e-6 for k in range(3)))

    def first_hit(o, d, skip=()):
        best = None
        for g, (lo, hi) in gbox.items():
            if g in skip or not ray_box(o, d, lo, hi):
                continue
            for i in group_tris[g]:
                t = ray_tri(o, d, *tri_pts[i])
                if t is not None and (best is None or t < best[0]):
                    best = (t, i)
        return best

    def hit_group(h):
        return tri_group[h[1]] if h else None

    def inside_group(p, g):
        d = norm((0.5773, 0.5871, 0.5683))
        lo, hi = gbox[g]
        if not all(lo[k] <= p[k] <= hi[k] for k in range(3)):
            return False
        hits = 0
        for i in group_tris[g]:
            if ray_tri(p, d, *tri_pts[i]) is not None:
                hits += 1
        return hits % 2 == 1

    def inside_any(p, groups):
        return [g for g in groups if inside_group(p, g)]

    # ---- the glass
    def bbox(g):
        lo, hi = gbox[g]
        return tuple(x + 1e-6 for x in lo), tuple(x - 1e-6 for x in hi)

    for g in GLASS_VOLUMES:
        if g not in by_group:
            continue
        fs = by_group[g]
        bad, nonman, vol = closed_report(g, fs)
        lo, hi = bbox(g)
        m = fs[0].mat
        d = mats.get(m, {})
        print('glass %-12s %5d tris, material %s (illum %s, Ni %s, Tf %s, Kd %s), bbox x %g..%g y %g..%g '
              'z %g..%g, volume %.5f m^3, %d open/inconsistent edges, %d edges not shared by exactly 2 faces'
              % (g, len(fs), m, illum(m), ' '.join(d.get('Ni', ['-'])), ' '.join(d.get('Tf', ['-'])),
                 ' '.join(d.get('Kd', ['-'])), lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], vol, bad, nonman))
        if bad or nonman:
            fail('glass %s is not watertight (%d open/inconsistent, %d non-manifold edges)' % (g, bad, nonman))
        if vol <= 0:
            fail('glass %s: signed volume %g (not outward)' % (g, vol))
        if illum(m) != '7' or d.get('Ni') != ['1.5']:
            fail('glass %s: illum %s Ni %s (want 7, 1.5)' % (g, illum(m), d.get('Ni')))
    # the pane: a box, flat faces, the size asked for
    if 'glass_wall' in by_group:
        fs = by_group['glass_wall']
        lo, hi = bbox('glass_wall')
        ext = sorted(hi[k] - lo[k] for k in range(3))
        if any(f.n[0] is not None for f in fs):
            fail('glass_wall carries vn (flat faces wanted)')
        if not (0.08 <= ext[0] <= 0.12 and 2.2 <= ext[1] <= 2.6 and 2.8 <= ext[2] <= 3.2):
            fail('glass_wall extents %s (want ~0.1 x 2.4 x 3)' % ext)
        if len(fs) != 12:
            fail('glass_wall has %d triangles (a box has 12)' % len(fs))
        if mats['glass_wall'].get('Tf') != ['0.95', '0.98', '0.97']:
            fail('glass_wall Tf %s' % mats['glass_wall'].get('Tf'))
        # no other geometry within 0.5 mm of the pane (it is framed, not clamped)
        grid_all = Grid(tri_pts, 0.5)
        worst = (1.0, None)
        for i in group_tris['glass_wall']:
            for p in tri_pts[i]:
                for j in grid_all.near(p, 0.01):
                    if tri_group[j] == 'glass_wall':
                        continue
                    dd = length(sub(p, closest_on_tri(p, *tri_pts[j])))
                    if dd < worst[0]:
                        worst = (dd, tri_group[j])
        print('glass_wall: %.3f x %.3f x %.3f m, nearest other surface to its corners %.4f m (%s)'
              % (ext[2], ext[1], ext[0], worst[0], worst[1]))
        if worst[0] < 0.0005:
            fail('glass_wall touches %s' % worst[1])
    # the sphere: analytic outward vn, segments, gap above its pedestal
    if 'glass_sphere' in by_group:
        fs = by_group['glass_sphere']
        lo, hi = bbox('glass_sphere')
        c = tuple(0.5 * (lo[k] + hi[k]) for k in range(3))
        r = 0.5 * (hi[1] - lo[1])
        worst_ang, worst_rad, inward = 0.0, 0.0, 0
        for f in fs:
            if any(n is None for n in f.n):
                fail('glass_sphere: face at line %d without vn' % f.line)
                break
            fn = facet_n(f)
            for vi, ni in zip(f.v, f.n):
                p, n = V[vi], VN[ni]
                exact = norm(sub(p, c))
                worst_ang = max(worst_ang, math.degrees(math.atan2(length(cross(n, exact)), dot(n, exact))))
                worst_rad = max(worst_rad, abs(length(sub(p, c)) - r))
                if dot(n, fn) <= 0:
                    inward += 1
        rings = len({round(V[vi][1], 5) for f in fs for vi in f.v}) - 1
        seg = len({round(math.atan2(V[vi][2] - c[2], V[vi][0] - c[0]), 4) for f in fs for vi in f.v
                   if abs(V[vi][1] - c[1]) < 1e-3})
        ped = [g for g in by_group if g.startswith('pedestal') and
               gbox[g][0][0] < c[0] < gbox[g][1][0] and gbox[g][0][2] < c[2] < gbox[g][1][2]]
        gap = lo[1] - max(gbox[g][1][1] - 1e-6 for g in ped) if ped else None
        print('glass_sphere: centre (%g, %g, %g), radius %g, %d segments x %d rings, vn: worst %.4f deg '
              'from analytic, %d against their facet, radius error %.1e; above %s by %s m'
              % (c[0], c[1], c[2], r, seg, rings, worst_ang, inward, worst_rad, ped,
                 '%.4f' % gap if gap is not None else '-'))
        if not 0.4 <= r <= 0.5:
            fail('glass_sphere radius %g' % r)
        if seg < 48 or rings < 24:
            fail('glass_sphere tessellation %d x %d (want >= 48 x 24)' % (seg, rings))
        if worst_ang > 0.05 or inward:
            fail('glass_sphere vn not analytic/outward (%.3f deg, %d inward)' % (worst_ang, inward))
        if gap is None or not 0.0005 <= gap <= 0.002:
            fail('glass_sphere: gap above the pedestal %s (want ~1 mm)' % gap)
        if mats['glass_sphere'].get('Tf') != ['1', '1', '1']:
            fail('glass_sphere Tf %s' % mats['glass_sphere'].get('Tf'))
    # the water: one horizontal plane, normal up, no vn, exactly the basin's opening
    if 'water' in by_group:
        fs = by_group['water']
        lo, hi = bbox('water')
        ys = {V[vi][1] for f in fs for vi in f.v}
        down = sum(1 for f in fs if facet_n(f)[1] < 0.999999)
        area = sum(0.5 * length(cross(sub(V[f.v[1]], V[f.v[0]]), sub(V[f.v[2]], V[f.v[0]]))) for f in fs)
        box_area = (hi[0] - lo[0]) * (hi[2] - lo[2])
        m = fs[0].mat
        print('water: %d tris, y %s, x %g..%g z %g..%g (%.3f x %.3f m), area %.5f of its bbox %.5f, '
              '%d faces not facing up, vn %s; material %s (illum %s, Ni %s, Tf %s)'
              % (len(fs), sorted(ys), lo[0], hi[0], lo[2], hi[2], hi[0] - lo[0], hi[2] - lo[2], area,
                 box_area, down, 'none' if all(f.n[0] is None for f in fs) else 'PRESENT', m, illum(m),
                 ' '.join(mats[m].get('Ni', ['-'])), ' '.join(mats[m].get('Tf', ['-']))))
        if len(ys) != 1:
            fail('water is not one horizontal plane: y values %s' % sorted(ys))
        if down:
            fail('water: %d faces whose geometric normal does not point up' % down)
        if any(f.n[0] is not None for f in fs):
            fail('water carries vn')
        if abs(area - box_area) > 1e-6:
            fail('water: area %.6f differs from its rectangle %.6f (holes or overlaps)' % (area, box_area))
        _, nonman, _ = closed_report('water', fs)
        if mats[m].get('Ni') != ['1.33'] or illum(m) != '7' or mats[m].get('Tf') != ['0.8', '0.92', '0.95']:
            fail('water material %s' % mats[m])
        # its edges lie on the basin's inner faces: just outside each edge
        # (below the surface) is basin stone; just inside is open water
        yw = next(iter(ys))
        basin = [g for g in by_group if g.startswith('basin') and g != 'basin_stones']
        miss = 0
        for k in range(7):
            f_ = (k + 0.5) / 7
            for (x, z, dx, dz) in ((lo[0], lo[2] + f_ * (hi[2] - lo[2]), -1, 0),
                                   (hi[0], lo[2] + f_ * (hi[2] - lo[2]), 1, 0),
                                   (lo[0] + f_ * (hi[0] - lo[0]), lo[2], 0, -1),
                                   (lo[0] + f_ * (hi[0] - lo[0]), hi[2], 0, 1)):
                for y in (yw - 0.02, yw + 0.02):
                    pout = (x + 0.003 * dx, y, z + 0.003 * dz)
                    pin = (x - 0.003 * dx, y, z - 0.003 * dz)
                    if not inside_any(pout, basin) or inside_any(pin, solid_groups):
                        miss += 1
        rim = min(bbox(g)[1][1] for g in basin if bbox(g)[1][1] > yw)
        bottom = max((bbox(g)[1][1] for g in basin if bbox(g)[1][1] < yw), default=None)
        print('water edges on the basin\'s inner faces: %d of 56 probes off; rim %.3f (%.3f above the '
              'water), bottom %s (inner depth %s)'
              % (miss, rim, rim - yw, bottom, '%.3f' % (rim - bottom) if bottom is not None else '-'))
        if miss:
            fail('water does not cover exactly the basin\'s inner opening (%d probes)' % miss)
        if not 0.005 <= rim - yw <= 0.08:
            fail('water %.3f below the rim' % (rim - yw))
        # something on the bottom
        stones = [g for g in by_group if g == 'basin_stones']
        if not stones:
            fail('nothing on the basin bottom')
    planar_glass = {}
    for g in glass_groups:
        fs = by_group[g]
        n0 = facet_n(fs[0])
        d0 = dot(n0, V[fs[0].v[0]])
        dev = max(abs(dot(n0, V[vi]) - d0) for f in fs for vi in f.v)
        planar_glass[g] = dev <= 1e-5
    print('glass portals by the engine\'s rule (one connected set per group): %s'
          % ', '.join('%s %s' % (g, 'planar' if planar_glass[g] else 'curved') for g in sorted(glass_groups)))

    # ---- mirrors
    mirror_planes, mirror_info = {}, {}
    up = (0.0, 1.0, 0.0)
    for g in sorted(mirror_groups):
        idx = group_tris[g]
        fs = by_group[g]
        a, b, c = tri_pts[idx[0]]
        n = norm(cross(sub(b, a), sub(c, a)))
        d0 = dot(n, a)
        pts = {p for i in idx for p in tri_pts[i]}
        dev = max(abs(dot(n, p) - d0) for p in pts)
        m = fs[0].mat
        md = mats[m]
        xs = [p[0] for p in pts]; ys = [p[1] for p in pts]; zs = [p[2] for p in pts]
        planar = dev <= 1e-5
        if planar:
            mirror_planes[g] = (n, d0, pts)
        # average facing (into the room)
        avg = norm(tuple(sum(facet_n(f)[k] for f in fs) for k in range(3)))
        mirror_info[g] = dict(planar=planar, normal=avg)
        print('mirror %-22s %3d tris, material %s (Kd %s, Ks %s, Ns %s, illum %s), %s, facing (%g,%g,%g), '
              'x %g..%g y %g..%g z %g..%g'
              % (g, len(idx), m, ' '.join(md.get('Kd', [])), ' '.join(md.get('Ks', [])),
                 ' '.join(md.get('Ns', [])), illum(m), 'planar (dev %.1e)' % dev if planar else 'curved',
                 round(avg[0], 4), round(avg[1], 4), round(avg[2], 4),
                 min(xs), max(xs), min(ys), max(ys), min(zs), max(zs)))
        if planar and len(idx) != 2:
            fail('planar mirror %s has %d triangles (want 2)' % (g, len(idx)))
        if not planar:
            # curved: smooth vn, unit, on the facing side
            bad = 0
            for f in fs:
                if any(ni is None for ni in f.n):
                    bad += 1
                    continue
                fn = facet_n(f)
                for ni in f.n:
                    if dot(VN[ni], fn) < 0.8:
                        bad += 1
            if bad:
                fail('curved mirror %s: %d corners without vn or with vn off its facet' % (g, bad))
        fg = 'frame_' + g[len('mirror_'):]
        if fg not in group_tris:
            fail('mirror %s has no frame group %s' % (g, fg))
            continue
        # sealed: points just outside the glass edge, between the glass and
        # the wall, and just in front of the glass edge lie inside the frame
        r = norm(cross(up, avg))
        unsealed, probes = 0, 0
        if planar:
            cen = (sum(xs) / len(xs), sum(ys) / len(ys), sum(zs) / len(zs))
            us = [dot(sub(p, cen), r) for p in pts]
            vs = [dot(sub(p, cen), up) for p in pts]
            u0, u1, v0, v1 = min(us), max(us), min(vs), max(vs)
            for k in range(9):
                f_ = (k + 0.5) / 9
                for (uu, vv) in ((u0 - 0.003, v0 + f_ * (v1 - v0)), (u1 + 0.003, v0 + f_ * (v1 - v0)),
                                 (u0 + f_ * (u1 - u0), v0 - 0.003), (u0 + f_ * (u1 - u0), v1 + 0.003),
                                 (u0 + 0.003, v0 + f_ * (v1 - v0)), (u0 + f_ * (u1 - u0), v1 - 0.003)):
                    for depth in (-0.019, -0.01, -0.001, 0.005):
                        p = add(add(cen, add(mul(r, uu), mul(up, vv))), mul(n, depth))
                        probes += 1
                        if not inside_group(p, fg):
                            unsealed += 1
        else:
            # along the top and bottom edges (behind the glass, at the glass
            # and just in front of it) and along the two vertical edges
            y0, y1 = min(ys), max(ys)
            edge_pts = [p for p in pts if abs(p[1] - y0) < 1e-6]
            for p in edge_pts:
                # the normal at this edge point
                nn = [VN[ni] for f in fs for vi, ni in zip(f.v, f.n) if V[vi] == p][0]
                for yy in (y0 - 0.003, y0 + 0.003, y1 - 0.003, y1 + 0.003):
                    for depth in (-0.015, -0.005, 0.005):
                        q = (p[0] + nn[0] * depth, yy, p[2] + nn[2] * depth)
                        probes += 1
                        if not inside_group(q, fg):
                            unsealed += 1
            us = sorted(edge_pts, key=lambda p: dot(p, r))
            for p, s in ((us[0], -1), (us[-1], 1)):
                for k in range(9):
                    yy = y0 + (k + 0.5) / 9 * (y1 - y0)
                    for du, dn in ((0.003, 0.0), (0.003, -0.015), (-0.003, 0.005), (0.0, -0.01)):
                        q = add((p[0], yy, p[2]), add(mul(r, s * du), mul(avg, dn)))
                        probes += 1
                        if not inside_group(q, fg):
                            unsealed += 1
        print('  %s sealed by %s: %d of %d probe points uncovered' % (g, fg, unsealed, probes))
        if unsealed:
            fail('mirror %s: %d probe points around its edge not covered by %s' % (g, unsealed, fg))

    # ---- cameras and spawn
    grid = Grid(tri_pts)
    floorish = lambda g: g.startswith(('floor_', 'threshold_'))
    ceilingish = lambda g: g.startswith(('ceiling_', 'beam_', 'lamp_'))
    glass_set = set(glass_groups)

    def check_eye(label, eye):
        down = first_hit(eye, (0, -1, 0))
        upw = first_hit(eye, (0, 1, 0))
        dg, ug = hit_group(down), hit_group(upw)
        if not dg or not floorish(dg):
            fail('%s: eye %s: below it is %s, not a floor' % (label, eye, dg))
        if not ug or not ceilingish(ug):
            fail('%s: eye %s: above it is %s, not a ceiling' % (label, eye, ug))
        inside = inside_any(eye, solid_groups)
        if inside:
            fail('%s: eye %s inside %s' % (label, eye, inside))
        dist, arg = grid.min_dist(eye, 5.0)
        near = tri_group[arg] if arg is not None else '-'
        if dist < 0.3:
            fail('%s: eye %s only %.3f m from %s' % (label, eye, dist, near))
        return dist, near

    sp = J['spawn']
    d, near = check_eye('spawn', tuple(sp['eye']))
    yaw = math.radians(sp['yaw_deg'])
    fwd = (-math.sin(yaw), 0.0, -math.cos(yaw))
    print('spawn eye %s yaw %g: clearance %.2f m (%s); looks at %s'
          % (sp['eye'], sp['yaw_deg'], d, near, hit_group(first_hit(tuple(sp['eye']), fwd))))
    aspect = 16.0 / 9.0

    def frame_rays(eye, vd, fov, nx=32, ny=18):
        right = norm(cross(vd, up))
        upv = cross(right, vd)
        th = math.tan(math.radians(fov / 2))
        for j in range(ny):
            for i in range(nx):
                sx = ((i + 0.5) / nx * 2 - 1) * th * aspect
                sy = (1 - (j + 0.5) / ny * 2) * th
                yield norm(add(vd, add(mul(right, sx), mul(upv, sy))))

    def group_normal_at(h, d):
        """Facet normal of the hit triangle, facing the ray."""
        a, b, c = tri_pts[h[1]]
        n = norm(cross(sub(b, a), sub(c, a)))
        return n

    def mirror_shows(eye, d, skip_first=()):
        """Follow d from eye; if it meets a mirror (directly or straight
        through the glass), reflect once and return (mirror, next group)."""
        h = first_hit(eye, d, skip=skip_first)
        g = hit_group(h)
        if g not in mirror_groups:
            return None, None
        p = add(eye, mul(d, h[0]))
        n = group_normal_at(h, d)       # the facet: fine for a what-does-it-see test
        r = reflect(d, n)
        h2 = first_hit(add(p, mul(r, 1e-4)), r)
        return g, hit_group(h2)

    seen_through_glass = {}
    cams_report = {}
    for name, c in J['cameras'].items():
        if 'path' in c:
            continue
        eye, at = tuple(c['eye']), tuple(c['at'])
        d, near = check_eye('cameras.' + name, eye)
        vd = norm(sub(at, eye))
        h = first_hit(eye, vd)
        hg = hit_group(h)
        angle = None
        if h:
            n = group_normal_at(h, vd)
            angle = math.degrees(math.acos(min(1.0, abs(dot(vd, n)))))
        cover = {}
        through = {}
        refl = {}
        for rd in frame_rays(eye, vd, c['fov']):
            hh = first_hit(eye, rd)
            g = hit_group(hh)
            cover[g] = cover.get(g, 0) + 1
            if g == 'glass_wall':
                g2 = hit_group(first_hit(eye, rd, skip=glass_set))
                through[g2] = through.get(g2, 0) + 1
            if g in mirror_groups:
                _, g2 = mirror_shows(eye, rd)
                refl[(g, g2)] = refl.get((g, g2), 0) + 1
        tot = sum(cover.values())
        top = sorted(cover.items(), key=lambda kv: -kv[1])[:6]
        print('camera %-14s eye %s at %s: clearance %.2f m (%s); centre ray hits %s at %.1f m, %s deg from '
              'its normal' % (name, list(eye), list(at), d, near, hg, h[0] if h else -1,
                              '%.1f' % angle if angle is not None else '-'))
        print('    frame: %s' % ', '.join('%s %d%%' % (g, round(100.0 * n_ / tot)) for g, n_ in top))
        if through:
            print('    through the glass wall (straight on): %s'
                  % ', '.join('%s %d' % kv for kv in sorted(through.items(), key=lambda kv: -kv[1])[:6]))
            for g2, n_ in through.items():
                if g2 in mirror_groups:
                    seen_through_glass.setdefault(name, {})[g2] = n_
        if refl:
            shows = {}
            for (g, g2), n_ in refl.items():
                shows.setdefault(g, {})[g2] = n_
            for g, dct in sorted(shows.items()):
                print('    mirror %s (%d rays) shows: %s' % (g, sum(dct.values()), ', '.join(
                    '%s %d' % kv for kv in sorted(dct.items(), key=lambda kv: -kv[1])[:6])))
        cams_report[name] = dict(hit=hg, angle=angle, dist=h[0] if h else None, cover=cover, tot=tot,
                                 refl=refl, vd=vd, eye=eye)

    def frac(name, g):
        r = cams_report.get(name)
        return r['cover'].get(g, 0) / float(r['tot']) if r else 0.0

    # per-camera subjects
    R = cams_report
    if 'glass_wall' in R:
        r = R['glass_wall']
        if r['hit'] != 'glass_wall' or not 10 <= r['angle'] <= 30 or not 1.5 <= r['dist'] <= 2.6:
            fail('camera glass_wall: centre ray hits %s at %s m, %s deg (want the glass wall, ~2 m, ~20 deg)'
                 % (r['hit'], r['dist'], r['angle']))
        if frac('glass_wall', 'glass_wall') < 0.3:
            fail('camera glass_wall: the glass fills only %.0f%% of the frame' % (100 * frac('glass_wall', 'glass_wall')))
    if 'glass_grazing' in R:
        r = R['glass_grazing']
        if r['hit'] != 'glass_wall' or not 74 <= r['angle'] <= 81:
            fail('camera glass_grazing: centre ray hits %s at %s deg (want the glass wall at 75-80 deg)'
                 % (r['hit'], r['angle']))
    if 'sphere' in R and 'glass_sphere' in by_group:
        r = R['sphere']
        lo, hi = bbox('glass_sphere')
        cs = tuple(0.5 * (lo[k] + hi[k]) for k in range(3))
        dc = length(sub(cs, r['eye']))
        off = math.degrees(math.acos(dot(r['vd'], norm(sub(cs, r['eye'])))))
        hb = first_hit(r['eye'], r['vd'], skip=glass_set | {'pedestal_sphere'})
        behind = hit_group(hb)
        bm = faces[hb[1]].mat if hb else None
        print('camera sphere: sphere centre %.2f m away, %.1f deg off the view axis, fills %.0f%% of the frame; '
              'behind it: %s (%s)' % (dc, off, 100 * frac('sphere', 'glass_sphere'), behind, bm))
        if not 1.2 <= dc <= 1.8 or off > 5 or frac('sphere', 'glass_sphere') < 0.1:
            fail('camera sphere does not frame the sphere')
        if not bm or not textured(bm):
            fail('camera sphere: no texture behind the sphere (%s)' % behind)
    if 'water' in R:
        r = R['water']
        if r['hit'] != 'water' or not 35 <= r['angle'] <= 55:
            fail('camera water: centre ray hits %s at %s deg from vertical (want the water at ~45)'
                 % (r['hit'], r['angle']))
    if 'water_grazing' in R:
        r = R['water_grazing']
        if r['hit'] != 'water' or not r['angle'] >= 74:
            fail('camera water_grazing: centre ray hits %s at %s deg (want the water, grazing)'
                 % (r['hit'], r['angle']))
    for name in ('mirror_glass', 'gallery_mirror'):
        if name not in R:
            continue
        r = R[name]
        glassy = sum(n_ for (g, g2), n_ in r['refl'].items() if g2 in GLASS_VOLUMES)
        print('camera %s: %d frame rays see a mirror that shows glass_sphere / glass_wall' % (name, glassy))
        if glassy < 10:
            fail('camera %s: no mirror showing the glass sphere or wall' % name)
    if not seen_through_glass:
        fail('no camera sees a mirror through the glass wall')
    else:
        print('mirrors seen through the glass wall: %s' % ', '.join(
            '%s from %s (%d rays)' % (g, cam, n_) for cam, dct in sorted(seen_through_glass.items())
            for g, n_ in sorted(dct.items())))
    # ---- tour path, walked by the player cylinder (r 0.25, up to 1.9 m)
    obstacles = [i for i, g in enumerate(tri_group) if not floorish(g)]
    ogrid = Grid([tri_pts[i] for i in obstacles])
    for name, c in J['cameras'].items():
        if 'path' not in c:
            continue
        path = c['path']
        worst = (0.3, None, 'nothing within 0.3 m')
        for k, pt in enumerate(path):
            d, near = check_eye('cameras.%s.path[%d]' % (name, k), tuple(pt['eye']))
            vd = norm(sub(tuple(pt['at']), tuple(pt['eye'])))
            print('  %s[%d] eye %s -> at %s: clearance %.2f (%s), looks at %s'
                  % (name, k, pt['eye'], pt['at'], d, near, hit_group(first_hit(tuple(pt['eye']), vd))))
        for k in range(len(path) - 1):
            a, b = path[k]['eye'], path[k + 1]['eye']
            L = length(sub(tuple(b), tuple(a)))
            n = max(1, int(L / 0.05))
            for s in range(n + 1):
                f_ = s / n
                x = a[0] + (b[0] - a[0]) * f_
                z = a[2] + (b[2] - a[2]) * f_
                for y in (0.1, 0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5, 1.7, 1.9):
                    dd, arg = ogrid.min_dist((x, y, z), 0.3)
                    if dd < worst[0]:
                        worst = (dd, (round(x, 2), y, round(z, 2)), tri_group[obstacles[arg]])
                    if dd < 0.25:
                        fail('cameras.%s: segment %d->%d: player at (%.2f, %.2f) hits %s (%.3f m at y %.1f)'
                             % (name, k, k + 1, x, z, tri_group[obstacles[arg]], dd, y))
                        break
        walked = sum(length(sub(tuple(path[k + 1]['eye']), tuple(path[k]['eye']))) for k in range(len(path) - 1))
        print('tour %s: %d points, %.1f m walked, tightest clearance %s'
              % (name, len(path), walked,
                 'none within 0.3 m' if worst[1] is None else '%.2f m at %s (%s)' % worst))

    # ---- lights
    Ls = J['lights']
    print('lights: %d, ambient %s' % (len(Ls), J.get('ambient')))
    if not 4 <= len(Ls) <= 7:
        fail('%d lights (want 4..7)' % len(Ls))
    for i, L in enumerate(Ls):
        p = tuple(L['position'])
        dd, arg = grid.min_dist(p, 1.0)
        ins = inside_any(p, solid_groups)
        print('  light %d at %s intensity %g: nearest surface %.2f m (%s)%s'
              % (i, L['position'], L['intensity'], dd, tri_group[arg] if arg is not None else '-',
                 ', INSIDE %s' % ins if ins else ''))
        if ins or dd < 0.03:
            fail('light %d at %s is inside or touching geometry' % (i, p))
        if not 4 <= L['intensity'] <= 8:
            fail('light %d intensity %g' % (i, L['intensity']))

    print('%s: %d failure(s)' % ('OK' if not FAIL else 'FAILED', len(FAIL)))
    return 1 if FAIL else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
