#!/usr/bin/env python3
"""Generate the level levels/funhouse/ (DESIGN section 2): a funhouse with a
hall of curved mirrors.

Writes funhouse.json, funhouse.obj, funhouse.mtl, textures/*.png (procedural,
encoded by tools/levelkit.py) and README.md.

Standard library only; no randomness except a fixed integer hash, so two
runs produce byte-identical files. The helpers (vectors, PNG writer, noise,
OBJ builder, boxes, lathe) come from tools/levelkit.py; the curved mirrors,
their shells and frames are this level's own.

    python3 tools/gen_funhouse.py            # writes levels/funhouse/
    python3 tools/gen_funhouse.py --out DIR  # writes elsewhere
    python3 tools/check_funhouse.py          # checks the result

Conventions: metres, right-handed, y up, floor at y = 0, ceiling at 3.2.
Every solid is a closed mesh wound counter-clockwise seen from outside;
every triangle is oriented against an explicit outward direction, so the
winding cannot depend on the order corners were listed in. Mirror sheets
are single-sided surfaces wound counter-clockwise seen from the reflecting
(room) side, and every one of their vertices carries the exact analytic
normal of the surface, pointing to that side.
"""
import json
import math
import os
import sys
from levelkit import write_mtl as write_materials
from levelkit import (Mesh, Solids, FBM, IDENT, PNoise, add, cam, ihash, mat_apply, mul, norm,
                      place, r4, write_png)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEVEL = 'funhouse'

def wall_frame(n):
    """Rows of the matrix whose columns are (right, up, n) for a vertical
    surface with horizontal normal n: local (u, y, depth) -> world."""
    n = norm(n)
    r = (n[2], 0.0, -n[0])                     # up x n: right, seen from the front
    return ((r[0], 0.0, n[0]), (r[1], 1.0, n[1]), (r[2], 0.0, n[2])), r, n


# --------------------------------------------------------------------------
# procedural textures
# --------------------------------------------------------------------------


def tex_checker(n=512):
    """4 x 4 marble tiles, alternating white / black, thin grout.
    Tile = 2 m -> 0.5 m tiles (hall floor)."""
    veins = FBM(4, 4, 5, 21)
    cloud = FBM(8, 8, 3, 22)
    t = n // 4
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            ti, tj = i // t, j // t
            white = (ti + tj) % 2 == 0
            w = veins.at(u, v)
            vein = abs(math.sin(2 * math.pi * (1.5 * (u + v) + 5.0 * w)))
            vein = vein ** 0.25
            c = cloud.at(u, v)
            if white:
                k = 0.80 + 0.12 * c
                k *= 0.78 + 0.22 * vein
                px = (k * 0.97, k * 0.96, k * 0.93)
            else:
                k = 0.06 + 0.04 * c + 0.16 * (1 - vein)
                px = (k, k * 0.98, k * 1.02)
            gi, gj = i % t, j % t
            if gi < 1 or gj < 1 or gi >= t - 1 or gj >= t - 1:
                px = (0.45, 0.44, 0.42)
            line.append(px)
        rows.append(line)
    return rows


def tex_planks(n=512):
    """8 rows of painted boards, staggered butt joints. Tile = 1.6 m ->
    boards 0.2 m x 0.8 m (entrance floor), alternating two paint tones."""
    grain = FBM(2, 16, 4, 11)
    fine = PNoise(64, 256, 12)
    rows = []
    for j in range(n):
        v = j / n
        row_i = j * 8 // n
        vy = (j * 8 % n) / n
        off = ((row_i * 5) % 8) / 8.0
        line = []
        for i in range(n):
            u = i / n
            uu = (u + off) % 1.0
            plank = int(uu * 2)
            pid = row_i * 2 + plank
            tone = 0.85 + 0.25 * ihash(pid, 3, 5)
            g = grain.at(u + 0.37 * pid, v)
            rings = 0.5 + 0.5 * math.sin(2 * math.pi * (vy * 3.0 + 6.0 * g + pid * 0.31))
            f = 0.93 + 0.14 * fine.at(u, v)
            k = tone * f * (0.84 + 0.2 * rings)
            r, gg, b = 0.58 * k, 0.36 * k, 0.20 * k
            edge_v = min(vy, 1 - vy) * (n / 8)
            edge_u = min((uu * 2) % 1.0, 1 - (uu * 2) % 1.0) * (n / 2)
            if edge_v < 1.0 or edge_u < 1.0:
                r, gg, b = r * 0.45, gg * 0.45, b * 0.45
            line.append((r, gg, b))
        rows.append(line)
    return rows


def tex_stripes(n=256):
    """Circus wall: 4 vertical stripes per tile, red and cream, with thin
    gold lines and a brushed-paint noise. Tile = 1 m -> 0.25 m stripes."""
    paint = FBM(4, 16, 4, 31)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            su = (u * 4) % 1.0
            c = 0.9 + 0.16 * (paint.at(u, v) - 0.5)
            if int(u * 4) % 2 == 0:
                px = (0.62 * c, 0.08 * c, 0.07 * c)
            else:
                px = (0.86 * c, 0.78 * c, 0.58 * c)
            if su < 0.02 or su > 0.98:
                px = (0.75 * c, 0.55 * c, 0.18 * c)
            line.append(px)
        rows.append(line)
    return rows


def tex_harlequin(n=256):
    """Entrance wall: a harlequin lattice of purple and teal diamonds (2
    across, 2 up per tile) outlined in gold. Tile = 1 m."""
    cloud = FBM(4, 4, 3, 51)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            a = (u * 2 + v * 2) % 1.0
            b = (u * 2 - v * 2) % 1.0
            ia = int((u * 2 + v * 2) // 1.0)
            ib = int((u * 2 - v * 2) // 1.0)
            c = 0.92 + 0.12 * cloud.at(u, v)
            if (ia + ib) % 2 == 0:
                px = (0.30 * c, 0.10 * c, 0.38 * c)
            else:
                px = (0.06 * c, 0.32 * c, 0.34 * c)
            if min(a, 1 - a, b, 1 - b) < 0.025:
                px = (0.72 * c, 0.56 * c, 0.20 * c)
            line.append(px)
        rows.append(line)
    return rows


def tex_plaster(n=256):
    a = FBM(4, 4, 5, 31)
    b = PNoise(64, 64, 32)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            k = 0.86 + 0.10 * (a.at(u, v) - 0.5) + 0.05 * (b.at(u, v) - 0.5)
            line.append((k, k * 0.975, k * 0.94))
        rows.append(line)
    return rows


def tex_pole(n=256):
    """Barber-pole stripes: two red and two white bands running diagonally,
    so u = turns and v = height / 0.5 m make a helix; thin darker seams."""
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            s = (2 * u + 2 * v) % 1.0
            px = (0.70, 0.06, 0.05) if s < 0.5 else (0.88, 0.86, 0.80)
            if min(abs(s - 0.5), s, 1 - s) < 0.015:
                px = (0.5 * px[0] + 0.2, 0.5 * px[1] + 0.15, 0.5 * px[2] + 0.05)
            line.append(px)
        rows.append(line)
    return rows


def tex_wood(n=256):
    """Furniture wood, grain along u. Tile = 1 m."""
    g = FBM(2, 8, 4, 71)
    fine = PNoise(32, 128, 72)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            w = g.at(u, v)
            ring = 0.5 + 0.5 * math.sin(2 * math.pi * (v * 10 + 4 * w))
            k = (0.78 + 0.25 * ring) * (0.92 + 0.16 * fine.at(u, v))
            line.append((0.56 * k, 0.34 * k, 0.18 * k))
        rows.append(line)
    return rows


TEXTURES = [
    ('checker_marble', tex_checker, 512),
    ('planks', tex_planks, 512),
    ('stripes', tex_stripes, 256),
    ('harlequin', tex_harlequin, 256),
    ('plaster', tex_plaster, 256),
    ('pole', tex_pole, 256),
    ('wood', tex_wood, 256),
]

# --------------------------------------------------------------------------
# materials: name -> dict(Kd, Ks, Ns, Ke, illum, tex, scale [m per repeat])
# --------------------------------------------------------------------------

MATERIALS = {}


def material(name, kd, ks=None, ns=None, tex=None, scale=1.0, ke=None, illum=2):
    MATERIALS[name] = dict(kd=kd, ks=ks, ns=ns, tex=tex, scale=scale, ke=ke, illum=illum)


# floors, walls, ceilings
material('floor_checker', (1.0, 1.0, 1.0), (0.25, 0.25, 0.25), 90, 'checker_marble', 2.0)
material('floor_planks', (1.0, 1.0, 1.0), (0.06, 0.06, 0.06), 40, 'planks', 1.6)
material('threshold_stone', (0.42, 0.40, 0.36), (0.05, 0.05, 0.05), 30)
material('wall_stripes', (1.0, 1.0, 1.0), None, None, 'stripes', 1.0)
material('wall_harlequin', (1.0, 1.0, 1.0), None, None, 'harlequin', 1.0)
material('wall_exterior', (0.6, 0.6, 0.6), None, None, 'plaster', 2.0)
material('trim_cream', (0.85, 0.80, 0.66), (0.08, 0.08, 0.08), 40)
material('ceiling_plaster', (0.42, 0.36, 0.58), None, None, 'plaster', 1.5)
# mirror shells and frames
material('shell_purple', (0.22, 0.08, 0.28), (0.1, 0.1, 0.1), 40)
material('frame_gold', (0.55, 0.40, 0.12), (0.5, 0.42, 0.25), 60)
# furniture and props
material('wood_light', (1.0, 1.0, 1.0), (0.08, 0.08, 0.08), 40, 'wood', 1.0)
material('wood_dark', (0.45, 0.40, 0.38), (0.1, 0.1, 0.1), 50, 'wood', 1.0)
material('pole_stripes', (1.0, 1.0, 1.0), (0.3, 0.3, 0.3), 60, 'pole', 0.5)
material('leather_red', (0.42, 0.06, 0.05), (0.15, 0.15, 0.15), 30)
material('brass', (0.45, 0.32, 0.10), (0.6, 0.5, 0.3), 80)
material('iron_black', (0.03, 0.03, 0.03), (0.1, 0.1, 0.1), 30)
material('booth_red', (0.50, 0.07, 0.06), (0.2, 0.2, 0.2), 60)
material('booth_cream', (0.80, 0.74, 0.58), (0.1, 0.1, 0.1), 40)
material('sign_blue', (0.05, 0.10, 0.40), (0.2, 0.2, 0.2), 60)
material('marble_white', (0.82, 0.80, 0.76), (0.2, 0.2, 0.2), 60)
material('ball_red', (0.55, 0.05, 0.04), (0.5, 0.5, 0.5), 120)
material('ball_blue', (0.05, 0.12, 0.55), (0.5, 0.5, 0.5), 120)
material('ball_yellow', (0.65, 0.50, 0.05), (0.5, 0.5, 0.5), 120)
material('lamp_glow', (0.9, 0.9, 0.88), None, None, ke=(1.0, 0.95, 0.85))
material('bulb_glow', (0.9, 0.8, 0.5), None, None, ke=(1.0, 0.8, 0.4))
# mirrors: one material per mirror
material('silver_convex', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
material('silver_concave', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
material('silver_wavy', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
material('silver_flat', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)

# --------------------------------------------------------------------------
# OBJ builder
# --------------------------------------------------------------------------


M = Mesh('Funhouse', 'tools/gen_funhouse.py', MATERIALS)
SOLIDS = Solids(M)
# The solids of this level's mesh, under the names the builders use.
planar_uv, flat_quad, box, grid_slab, lathe, cylinder, sphere = (
    SOLIDS.planar_uv,
    SOLIDS.flat_quad,
    SOLIDS.box,
    SOLIDS.grid_slab,
    SOLIDS.lathe,
    SOLIDS.cylinder,
    SOLIDS.sphere)


def textured_cylinder(mat, r, y0, y1, centre, seg=32):
    """Closed vertical cylinder with wrapped UVs on its side (u = turns,
    v = height / scale, so a diagonal texture becomes a helix) and planar UVs
    on its caps; every face carries vn (radial on the side, +-y on caps)."""
    s = MATERIALS[mat]['scale']
    cx, cz = centre

    def P(a, y):
        return (cx + r * math.cos(a), y, cz + r * math.sin(a))

    for k in range(seg):
        a0 = 2 * math.pi * k / seg
        a1 = 2 * math.pi * (k + 1) / seg
        am = 0.5 * (a0 + a1)
        n0 = (math.cos(a0), 0.0, math.sin(a0))
        n1 = (math.cos(a1), 0.0, math.sin(a1))
        u0, u1 = k / seg, (k + 1) / seg
        M.quad(mat, (P(a0, y0), P(a1, y0), P(a1, y1), P(a0, y1)),
               (math.cos(am), 0.0, math.sin(am)),
               ((u0, y0 / s), (u1, y0 / s), (u1, y1 / s), (u0, y1 / s)), (n0, n1, n1, n0))
        for y, sy in ((y0, -1.0), (y1, 1.0)):
            pts = ((cx, y, cz), P(a0, y), P(a1, y))
            M.tri(mat, pts, (0.0, sy, 0.0), [planar_uv(mat, p, (0, sy, 0)) for p in pts],
                  ((0.0, sy, 0.0),) * 3)


# --------------------------------------------------------------------------
# curved pieces: annular sectors, strip prisms, cylinder and wavy sheets
# --------------------------------------------------------------------------


def polar(c, r, a, y):
    """Point at angle a (radians, from +x towards +z) and radius r about
    the vertical axis through (c[0], c[1]) in the xz plane."""
    return (c[0] + r * math.cos(a), y, c[1] + r * math.sin(a))


def arc_band(mat, c, r0, r1, a0, a1, y0, y1, seg):
    """Closed annular sector: radii r0 < r1 about the vertical axis through
    c = (x, z), angles a0 < a1 (degrees), heights y0 < y1. The curved faces
    carry exact radial vn, the flat ones their face normal."""
    assert r0 < r1 and a0 < a1 and y0 < y1
    A = [math.radians(a0 + (a1 - a0) * k / seg) for k in range(seg + 1)]
    up, dn = (0.0, 1.0, 0.0), (0.0, -1.0, 0.0)
    for k in range(seg):
        ka, kb = A[k], A[k + 1]
        am = 0.5 * (ka + kb)
        ra = (math.cos(ka), 0.0, math.sin(ka))
        rb = (math.cos(kb), 0.0, math.sin(kb))
        rm = (math.cos(am), 0.0, math.sin(am))
        for r, s in ((r1, 1.0), (r0, -1.0)):
            M.quad(mat, (polar(c, r, ka, y0), polar(c, r, kb, y0), polar(c, r, kb, y1),
                         polar(c, r, ka, y1)), mul(rm, s), None,
                   (mul(ra, s), mul(rb, s), mul(rb, s), mul(ra, s)))
        for y, n in ((y1, up), (y0, dn)):
            M.quad(mat, (polar(c, r0, ka, y), polar(c, r0, kb, y), polar(c, r1, kb, y),
                         polar(c, r1, ka, y)), n, None, (n, n, n, n))
    for a, s in ((A[0], -1.0), (A[-1], 1.0)):
        t = (-math.sin(a) * s, 0.0, math.cos(a) * s)     # outward: along the arc
        M.quad(mat, (polar(c, r0, a, y0), polar(c, r1, a, y0), polar(c, r1, a, y1),
                     polar(c, r0, a, y1)), t, None, (t, t, t, t))


def strip_prism(mat, front, back, y0, y1):
    """Closed vertical prism between a front polyline and a back polyline
    (lists of (x, z) of equal length, back[k] the projection of front[k]
    onto a wall), from y0 to y1; split into strips so every edge is shared.
    Flat shaded."""
    n = len(front)
    assert n == len(back) and n >= 2

    def P(q, y):
        return (q[0], y, q[1])

    def away(a, b, frm):
        """Horizontal normal of segment ab pointing away from point frm."""
        d = (b[0] - a[0], b[1] - a[1])
        nn = (d[1], 0.0, -d[0])
        mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        if nn[0] * (mid[0] - frm[0]) + nn[2] * (mid[1] - frm[1]) < 0:
            nn = (-nn[0], 0.0, -nn[2])
        return nn

    for k in range(n - 1):
        f0, f1, b0, b1 = front[k], front[k + 1], back[k], back[k + 1]
        bm = ((b0[0] + b1[0]) / 2, (b0[1] + b1[1]) / 2)
        fm = ((f0[0] + f1[0]) / 2, (f0[1] + f1[1]) / 2)
        flat_quad(mat, [P(f0, y0), P(f1, y0), P(f1, y1), P(f0, y1)], away(f0, f1, bm))
        flat_quad(mat, [P(b0, y0), P(b1, y0), P(b1, y1), P(b0, y1)], away(b0, b1, fm))
        for y, s in ((y1, 1.0), (y0, -1.0)):
            flat_quad(mat, [P(f0, y), P(f1, y), P(b1, y), P(b0, y)], (0.0, s, 0.0))
    for k, kn in ((0, 1), (n - 1, n - 2)):
        f, b = front[k], back[k]
        flat_quad(mat, [P(f, y0), P(b, y0), P(b, y1), P(f, y1)], away(f, b, front[kn]))


MIRRORS = []       # for the report / README


def cylinder_mirror(name, mat, c, R, a0, a1, y0, y1, seg, rows, convex):
    """A vertical cylinder section: radius R about the axis through
    c = (x, z), angles a0..a1 (degrees, from +x towards +z), heights y0..y1.
    convex: the reflecting side is the outside (normal = radial), else the
    inside (normal = -radial). Exact analytic vn on every vertex."""
    M.group('mirror_' + name)
    s = 1.0 if convex else -1.0
    A = [math.radians(a0 + (a1 - a0) * k / seg) for k in range(seg + 1)]
    Y = [y0 + (y1 - y0) * j / rows for j in range(rows + 1)]
    for k in range(seg):
        ka, kb = A[k], A[k + 1]
        am = 0.5 * (ka + kb)
        na = (s * math.cos(ka), 0.0, s * math.sin(ka))
        nb = (s * math.cos(kb), 0.0, s * math.sin(kb))
        nm = (s * math.cos(am), 0.0, s * math.sin(am))
        for j in range(rows):
            M.quad(mat, (polar(c, R, ka, Y[j]), polar(c, R, kb, Y[j]), polar(c, R, kb, Y[j + 1]),
                         polar(c, R, ka, Y[j + 1])), nm, None, (na, nb, nb, na))
    amid = math.radians(0.5 * (a0 + a1))
    axis = (s * math.cos(amid), 0.0, s * math.sin(amid))     # normal at the arc middle
    apex = polar(c, R, amid, 0.5 * (y0 + y1))
    MIRRORS.append(dict(group='mirror_' + name, material=mat, kind='convex' if convex else 'concave',
                        axis_xz=[round(c[0], 4), round(c[1], 4)], radius=R,
                        arc=[a0, a1], y=[y0, y1], seg=seg, rows=rows,
                        apex=[round(v, 4) for v in apex], normal_mid=[round(v, 4) for v in axis],
                        tris=M.group_tris['mirror_' + name]))


def wavy_mirror(name, mat, wall_point, n, width, y0, y1, depth, amp, waves, vamp, vwaves,
                nu, nv, frame=0.08, ov=0.015):
    """A panel width x (y1 - y0) whose mean plane lies `depth` in front of
    the wall face through wall_point (inward normal n), displaced along n by
    d(u, y) = amp sin(2 pi waves (u + w/2) / w) + vamp sin(2 pi vwaves (y - y0) / h).
    Normal = n - dd/du r - dd/dy up (exact). Behind it a diffuse panel; round
    it a frame from 1 cm inside the wall to 1.2 cm proud of the highest crest,
    overlapping the sheet's edge by `ov`."""
    rows, r, n = wall_frame(n)
    t = (wall_point[0], 0.0, wall_point[2])
    hw, h = width / 2, y1 - y0
    ku = 2 * math.pi * waves / width
    kv = 2 * math.pi * vwaves / h

    def D(u, y):
        return depth + amp * math.sin(ku * (u + hw)) + vamp * math.sin(kv * (y - y0))

    def P(u, y):
        return add(mat_apply(rows, (u, y, D(u, y))), t)

    def N(u, y):
        du = amp * ku * math.cos(ku * (u + hw))
        dy = vamp * kv * math.cos(kv * (y - y0))
        return norm(mat_apply(rows, (-du, -dy, 1.0)))

    M.group('mirror_' + name)
    U = [-hw + width * i / nu for i in range(nu + 1)]
    Yv = [y0 + h * j / nv for j in range(nv + 1)]
    for i in range(nu):
        for j in range(nv):
            q = [(U[i], Yv[j]), (U[i + 1], Yv[j]), (U[i + 1], Yv[j + 1]), (U[i], Yv[j + 1])]
            um, ym = 0.5 * (U[i] + U[i + 1]), 0.5 * (Yv[j] + Yv[j + 1])
            M.quad(mat, [P(*p) for p in q], N(um, ym), None, [N(*p) for p in q])
    tris = M.group_tris['mirror_' + name]
    M.group('frame_' + name)
    crest = depth + amp + vamp
    trough = depth - amp - vamp
    d0, d1 = -0.01, crest + 0.012
    # the diffuse panel covering the back of the sheet (hidden in the frame)
    box('shell_purple', (-hw - 0.03, y0 - 0.03, d0), (hw + 0.03, y1 + 0.03, trough - 0.006), rows, t)
    f = frame
    box('frame_gold', (-hw - f, y0 - f, d0), (hw + f, y0 + ov, d1), rows, t)
    box('frame_gold', (-hw - f, y1 - ov, d0), (hw + f, y1 + f, d1), rows, t)
    box('frame_gold', (-hw - f, y0 + ov, d0), (-hw + ov, y1 - ov, d1), rows, t)
    box('frame_gold', (hw - ov, y0 + ov, d0), (hw + f, y1 - ov, d1), rows, t)
    centre = add(t, mat_apply(rows, (0.0, 0.5 * (y0 + y1), depth)))
    MIRRORS.append(dict(group='mirror_' + name, material=mat, kind='wavy',
                        centre=[round(v, 4) for v in centre], normal=[round(v, 4) for v in n],
                        right=[round(v, 4) for v in r], width=width, y=[y0, y1], depth=depth,
                        amp=amp, waves=waves, vamp=vamp, vwaves=vwaves, nu=nu, nv=nv,
                        tris=tris))


def flat_mirror(name, mat, wall_point, n, width, y0, y1, frame=0.06):
    """A planar mirror hung 2 cm in front of the wall face through
    wall_point with inward normal n (horizontal), centred on wall_point
    horizontally, spanning y0..y1. Its frame (group frame_<name>) is four
    boxes from 1 cm inside the wall to 1 cm proud of the glass, overlapping
    the glass edge by 1 cm, so the gap behind the glass is sealed. Its vn
    is the plane normal."""
    rows, r, n = wall_frame(n)
    t = (wall_point[0], 0.0, wall_point[2])
    hw = width / 2
    ov = 0.01
    M.group('mirror_' + name)
    pts = [add(mat_apply(rows, p), t) for p in
           ((-hw, y0, 0.02), (hw, y0, 0.02), (hw, y1, 0.02), (-hw, y1, 0.02))]
    M.quad(mat, pts, n, None, (n, n, n, n))
    M.group('frame_' + name)
    d0, d1 = -0.01, 0.03
    box('frame_gold', (-hw - frame, y0 - frame, d0), (hw + frame, y0 + ov, d1), rows, t)
    box('frame_gold', (-hw - frame, y1 - ov, d0), (hw + frame, y1 + frame, d1), rows, t)
    box('frame_gold', (-hw - frame, y0 + ov, d0), (-hw + ov, y1 - ov, d1), rows, t)
    box('frame_gold', (hw - ov, y0 + ov, d0), (hw + frame, y1 - ov, d1), rows, t)
    centre = add(t, add(mul(n, 0.02), (0, (y0 + y1) / 2, 0)))
    MIRRORS.append(dict(group='mirror_' + name, material=mat, kind='planar',
                        centre=[round(v, 4) for v in centre], normal=[round(v, 4) for v in n],
                        width=width, y=[y0, y1], tris=2))


# --------------------------------------------------------------------------
# floor plan
# --------------------------------------------------------------------------

T = 0.2            # wall thickness
H = 3.2            # ceiling height
WALL_Y = (-0.1, H + 0.1)   # walls reach into the floor and ceiling slabs

# interior rectangles (x0, x1, z0, z1), between wall faces
ROOMS = {
    'hall': (-6.0, 6.0, -8.0, 4.0),
    'entrance': (-4.0, 4.0, 4.2, 10.0),
}
FLOOR_MAT = {'hall': 'floor_checker', 'entrance': 'floor_planks'}
WALL_MAT = {'hall': 'wall_stripes', 'entrance': 'wall_harlequin'}
DOOR = (-0.7, 0.7, 2.3)      # hall <-> entrance doorway in the wall z = 4.1

# walls: name, axis ('x': runs along x at z = c; 'z': runs along z at x = c),
# c, extent (a, b) (walls that butt into another reach 1 cm into it),
# openings [(lo, hi, top)]. Each wall is split into separate boxes wherever
# another wall meets it, so every face lies in one room (one material).
WALLS = [
    ('wall_hall_north', 'x', -8.1, (-6.2, 6.2), []),
    ('wall_hall_west', 'z', -6.1, (-8.01, 4.01), []),
    ('wall_hall_east', 'z', 6.1, (-8.01, 4.01), []),
    ('wall_hall_south', 'x', 4.1, (-6.2, 6.2), [DOOR]),
    ('wall_entrance_west', 'z', -4.1, (4.19, 10.01), []),
    ('wall_entrance_east', 'z', 4.1, (4.19, 10.01), []),
    ('wall_entrance_south', 'x', 10.1, (-4.2, 4.2), []),
]


def wall_breaks(axis, c, a, b):
    """Centre lines of the perpendicular walls that meet this one inside it."""
    out = []
    for _, ax2, c2, (a2, b2), _ in WALLS:
        if ax2 != axis and a2 - T <= c <= b2 + T and c2 - T / 2 > a + 1e-6 and c2 + T / 2 < b - 1e-6:
            out.append(c2)
    return out


def room_at(x, z, grow=0.0):
    for name, (x0, x1, z0, z1) in ROOMS.items():
        if x0 - grow <= x <= x1 + grow and z0 - grow <= z <= z1 + grow:
            return name
    return None


def wall_face_mat(c, n):
    if abs(n[1]) > 0.5:
        return 'trim_cream'
    p = add(c, mul(n, 0.05))
    r = room_at(p[0], p[2])
    if r:
        return WALL_MAT[r]
    return 'trim_cream' if room_at(p[0], p[2], T) else 'wall_exterior'


def build_walls():
    for name, axis, c, (a, b), openings in WALLS:
        M.group(name)
        breaks = wall_breaks(axis, c, a, b)
        cuts = sorted([a, b] + [o[0] for o in openings] + [o[1] for o in openings] + breaks)
        holes = [(o[0], o[1]) for o in openings]
        for s0, s1 in zip(cuts, cuts[1:]):
            if any(abs(s0 - h0) < 1e-9 and abs(s1 - h1) < 1e-9 for h0, h1 in holes):
                continue
            if axis == 'x':
                box(wall_face_mat, (s0, WALL_Y[0], c - T / 2), (s1, WALL_Y[1], c + T / 2))
            else:
                box(wall_face_mat, (c - T / 2, WALL_Y[0], s0), (c + T / 2, WALL_Y[1], s1))
        for lo, hi, top in openings:        # lintels
            if axis == 'x':
                box(wall_face_mat, (lo, top, c - T / 2), (hi, WALL_Y[1], c + T / 2))
            else:
                box(wall_face_mat, (c - T / 2, top, lo), (c + T / 2, WALL_Y[1], hi))
    for name, axis, c, _, openings in WALLS:
        for k, (lo, hi, _top) in enumerate(openings):
            M.group('threshold_%s_%d' % (name[5:], k + 1))
            if axis == 'x':
                grid_slab('threshold_stone', [lo, hi], [c - T / 2, c + T / 2], -0.1, 0.0)
            else:
                grid_slab('threshold_stone', [c - T / 2, c + T / 2], [lo, hi], -0.1, 0.0)


def build_floors_ceilings():
    for rname, (x0, x1, z0, z1) in ROOMS.items():
        xs, zs = {x0, x1}, {z0, z1}
        for _, axis, c, _, openings in WALLS:
            for lo, hi, _ in openings:
                if axis == 'x' and min(abs(c - z0), abs(c - z1)) - T / 2 < 1e-6 and x0 <= lo and hi <= x1:
                    xs |= {lo, hi}
                if axis == 'z' and min(abs(c - x0), abs(c - x1)) - T / 2 < 1e-6 and z0 <= lo and hi <= z1:
                    zs |= {lo, hi}
        M.group('floor_' + rname)
        grid_slab(FLOOR_MAT[rname], sorted(xs), sorted(zs), -0.1, 0.0)
        M.group('ceiling_' + rname)
        box('ceiling_plaster', (x0, H, z0), (x1, H + 0.1, z1))


# --------------------------------------------------------------------------
# the three curved mirrors (geometry constants, used by JSON and README too)
# --------------------------------------------------------------------------

# convex: outside of a vertical cylinder, a bulge in the hall's west wall
CVX_C = (-6.4, -2.0)        # axis (x, z)
CVX_R = 1.0
CVX_ARC = (-60.0, 60.0)     # degrees from +x: the middle faces +x, into the hall
CVX_Y = (0.3, 2.3)
CVX_SEG, CVX_ROWS = 96, 12

# concave: inside of a vertical cylinder, set into the hall's north wall
CCV_R = 3.5
CCV_APEX_Z = -7.85          # the middle of the arc, 15 cm in front of the wall
CCV_C = (0.0, CCV_APEX_Z + CCV_R)   # axis (x, z) = centre of curvature
CCV_ARC = (-120.0, -60.0)   # degrees from +x: the middle looks along -z from C
CCV_Y = (0.2, 2.4)
CCV_SEG, CCV_ROWS = 128, 12
CCV_FOCUS = (0.0, CCV_APEX_Z + CCV_R / 2)   # focal line (x, z): R/2 from the apex on the axis

# wavy: a panel on the hall's east wall
WAVY_WALL = (6.0, 0.0, -2.0)
WAVY_N = (-1.0, 0.0, 0.0)
WAVY_W, WAVY_Y = 2.4, (0.35, 2.35)
WAVY_DEPTH = 0.12           # mean plane 12 cm in front of the wall face
WAVY_AMP, WAVY_WAVES = 0.045, 2.0
WAVY_VAMP, WAVY_VWAVES = 0.012, 1.0
WAVY_NU, WAVY_NV = 128, 32

# planar: on the hall side of the south wall, east of the doorway
FLAT_WALL = (3.5, 0.0, 4.0)
FLAT_N = (0.0, 0.0, -1.0)
FLAT_W, FLAT_Y = 1.2, (0.4, 2.4)


def build_convex():
    """Mirror on the outside of the cylinder; behind it a floor-to-ceiling
    shell (the cylinder 5 mm inside the sheet, out to 4 degrees beyond the
    sheet, back to 1 cm inside the wall), and a gold frame of annular bands
    on its four edges, overlapping the sheet by >= 1 cm and 1.2 cm proud."""
    c, R = CVX_C, CVX_R
    a0, a1 = CVX_ARC
    y0, y1 = CVX_Y
    cylinder_mirror('convex', 'silver_convex', c, R, a0, a1, y0, y1, CVX_SEG, CVX_ROWS, True)
    M.group('frame_convex')
    wall_x = ROOMS['hall'][0] - 0.01
    seg = 96
    am0, am1 = a0 - 4.0, a1 + 4.0
    front = []
    for k in range(seg + 1):
        a = math.radians(am0 + (am1 - am0) * k / seg)
        p = polar(c, R - 0.005, a, 0.0)
        assert p[0] > wall_x + 0.02
        front.append((p[0], p[2]))
    back = [(wall_x, q[1]) for q in front]
    strip_prism('shell_purple', front, back, -0.05, H + 0.05)
    ov = math.degrees(0.012 / R)
    arc_band('frame_gold', c, R - 0.015, R + 0.012, a0 - 3.5, a1 + 3.5, y0 - 0.06, y0 + 0.01, 48)
    arc_band('frame_gold', c, R - 0.015, R + 0.012, a0 - 3.5, a1 + 3.5, y1 - 0.01, y1 + 0.06, 48)
    arc_band('frame_gold', c, R - 0.02, R + 0.016, a0 - 5.0, a0 + ov, y0 - 0.07, y1 + 0.07, 4)
    arc_band('frame_gold', c, R - 0.02, R + 0.016, a1 - ov, a1 + 5.0, y0 - 0.07, y1 + 0.07, 4)


def build_concave():
    """Mirror on the inside of the cylinder, set into the north wall: behind
    it a floor-to-ceiling shell filling the space between the arc (5 mm
    behind the sheet) and the wall, and a gold frame of annular bands."""
    c, R = CCV_C, CCV_R
    a0, a1 = CCV_ARC
    y0, y1 = CCV_Y
    cylinder_mirror('concave', 'silver_concave', c, R, a0, a1, y0, y1, CCV_SEG, CCV_ROWS, False)
    M.group('frame_concave')
    wall_z = ROOMS['hall'][2] - 0.01
    seg = 96
    am0, am1 = a0 - 2.0, a1 + 2.0
    front = []
    for k in range(seg + 1):
        a = math.radians(am0 + (am1 - am0) * k / seg)
        p = polar(c, R + 0.005, a, 0.0)
        assert p[2] > wall_z + 0.05
        front.append((p[0], p[2]))
    back = [(q[0], wall_z) for q in front]
    strip_prism('shell_purple', front, back, -0.05, H + 0.05)
    ov = math.degrees(0.012 / R)
    arc_band('frame_gold', c, R - 0.012, R + 0.015, a0 - 1.5, a1 + 1.5, y0 - 0.07, y0 + 0.01, 48)
    arc_band('frame_gold', c, R - 0.012, R + 0.015, a0 - 1.5, a1 + 1.5, y1 - 0.01, y1 + 0.07, 48)
    arc_band('frame_gold', c, R - 0.016, R + 0.02, a0 - 2.5, a0 + ov, y0 - 0.08, y1 + 0.08, 4)
    arc_band('frame_gold', c, R - 0.016, R + 0.02, a1 - ov, a1 + 2.5, y0 - 0.08, y1 + 0.08, 4)


def build_wavy():
    wavy_mirror('wavy', 'silver_wavy', WAVY_WALL, WAVY_N, WAVY_W, WAVY_Y[0], WAVY_Y[1],
                WAVY_DEPTH, WAVY_AMP, WAVY_WAVES, WAVY_VAMP, WAVY_VWAVES, WAVY_NU, WAVY_NV)


# --------------------------------------------------------------------------
# props (each piece its own group)
# --------------------------------------------------------------------------


def bench(name, x, z, yaw, length=1.6):
    """An upholstered bench on two wooden end frames; length along local x."""
    m, t = place(x, z, yaw)
    M.group(name)
    hl = length / 2
    box('leather_red', (-hl, 0.38, -0.22), (hl, 0.46, 0.22), m, t)
    for sx in (-1, 1):
        cx = sx * (hl - 0.12)
        box('wood_dark', (cx - 0.03, 0.0, -0.2), (cx + 0.03, 0.38, 0.2), m, t)
    box('wood_dark', (-hl + 0.15, 0.12, -0.02), (hl - 0.15, 0.18, 0.02), m, t)


def striped_post(name, x, z, h=2.0, r=0.07):
    """A barber-pole post: turned iron foot, red-and-white helix, brass ball."""
    M.group(name)
    t = (x, 0.0, z)
    lathe('iron_black', [(0, 0), (0.18, 0), (0.18, 0.03), (0.1, 0.07), (0.09, 0.1), (0, 0.1)],
          24, IDENT, t)
    textured_cylinder('pole_stripes', r, 0.09, h - 0.02, (x, z), 32)
    lathe('brass', [(0, h - 0.04), (r + 0.015, h - 0.04), (r + 0.015, h), (0, h)], 32, IDENT, t)
    sphere('brass', 0.085, (x, h + 0.075, z), 16, 8)


def pedestal_ball(name, x, z, ball_mat, r=0.28, w=0.5, h=0.9):
    M.group(name)
    box('marble_white', (x - w / 2 - 0.04, 0.0, z - w / 2 - 0.04), (x + w / 2 + 0.04, 0.08, z + w / 2 + 0.04))
    box('marble_white', (x - w / 2, 0.08, z - w / 2), (x + w / 2, h - 0.05, z + w / 2))
    box('marble_white', (x - w / 2 - 0.03, h - 0.05, z - w / 2 - 0.03), (x + w / 2 + 0.03, h, z + w / 2 + 0.03))
    sphere(ball_mat, r, (x, h + r - 0.01, z), 32, 16)


def ceiling_lamp(name, x, z):
    """A glowing rose on the ceiling above the point light (never around it,
    so the lamp casts no shadow)."""
    M.group(name)
    lathe('lamp_glow', [(0, H - 0.1), (0.16, H - 0.1), (0.19, H - 0.06), (0.19, H + 0.02), (0, H + 0.02)],
          24, IDENT, (x, 0.0, z))


def ticket_booth(x0, z1, xw, zw):
    """Kiosk in the corner of the entrance's east wall (x = xw) and north
    wall (z = zw), its window facing +z (the street door): a red counter
    body, cream posts and panels, a roof and a striped sign board. It sinks
    1 cm into both walls."""
    M.group('ticket_booth')
    xe, zn = xw + 0.01, zw - 0.01
    box('booth_red', (x0, 0.0, zn), (xe, 1.05, z1))
    box('wood_light', (x0 + 0.06, 1.05, z1 - 0.25), (xw - 0.06, 1.1, z1 + 0.12))       # counter
    for xa, xb in ((x0, x0 + 0.1), (xw - 0.1, xe)):
        box('booth_cream', (xa, 1.05, z1 - 0.1), (xb, 2.3, z1))                            # front posts
    for xa, xb in ((x0, x0 + 0.06), (xw - 0.06, xe)):
        box('booth_cream', (xa, 1.05, zn), (xb, 2.3, z1 - 0.1))                            # side panels
    box('booth_cream', (x0 + 0.06, 1.05, zn), (xw - 0.06, 2.3, zw + 0.06))                 # back panel
    box('booth_red', (x0 - 0.1, 2.3, zn), (xe, 2.42, z1 + 0.12))                           # roof
    box('pole_stripes', (x0 + 0.1, 2.42, z1 + 0.02), (xw - 0.1, 2.85, z1 + 0.08))          # sign
    # a ticket roll on the counter
    M.group('ticket_roll')
    cylinder('booth_red', 0.06, 1.1, 1.18, 24, IDENT, (0.5 * (x0 + xw), 0.0, z1 - 0.08))


def door_sign(z_face):
    """A blue board above the doorway on the entrance side, ringed with
    glowing bulbs (each sunk 1.5 cm into the board)."""
    M.group('sign_doorway')
    x0, x1, y0, y1 = -1.1, 1.1, 2.42, 2.95
    box('sign_blue', (x0, y0, z_face - 0.01), (x1, y1, z_face + 0.05))
    box('frame_gold', (x0 + 0.12, y0 + 0.12, z_face + 0.05), (x1 - 0.12, y1 - 0.12, z_face + 0.06))
    M.group('bulbs_doorway')
    zc = z_face + 0.05 + 0.035 - 0.015
    k = 0
    for i in range(9):
        x = x0 + 0.06 + (x1 - x0 - 0.12) * i / 8
        for y in (y0 + 0.06, y1 - 0.06):
            sphere('bulb_glow', 0.035, (x, y, zc), 10, 5)
            k += 1
    for y in (y0 + 0.06 + (y1 - y0 - 0.12) / 3, y0 + 0.06 + 2 * (y1 - y0 - 0.12) / 3):
        for x in (x0 + 0.06, x1 - 0.06):
            sphere('bulb_glow', 0.035, (x, y, zc), 10, 5)


def front_door(z_face):
    """The closed street door of the entrance (a leaf set 1 cm into the
    south wall, with brass knobs): it never opens."""
    M.group('door_street')
    box('wood_dark', (-0.55, 0.0, z_face - 0.06), (0.55, 2.2, z_face + 0.01))
    for y0, y1 in ((0.2, 1.0), (1.2, 2.0)):
        for xa, xb in ((-0.45, -0.05), (0.05, 0.45)):
            box('wood_light', (xa, y0, z_face - 0.075), (xb, y1, z_face - 0.05))
    sphere('brass', 0.035, (0.42, 1.05, z_face - 0.1), 16, 8)
    cylinder('brass', 0.012, 0.05, 0.09, 12, ((1, 0, 0), (0, 0, 1), (0, -1, 0)), (0.42, 1.05, z_face))


LIGHTS = [
    # hall of mirrors
    ((-3.0, 2.8, -5.0), (1.0, 0.92, 0.85), 7.0),
    ((3.0, 2.8, -5.0), (0.88, 0.92, 1.0), 7.0),
    ((-3.0, 2.8, 1.0), (1.0, 0.92, 0.85), 7.0),
    ((3.0, 2.8, 1.0), (0.88, 0.92, 1.0), 7.0),
    # entrance
    ((-2.0, 2.8, 7.1), (1.0, 0.88, 0.72), 5.0),
    ((2.0, 2.8, 7.1), (1.0, 0.88, 0.72), 5.0),
]
LIGHT_ROOMS = ['hall', 'hall', 'hall', 'hall', 'entrance', 'entrance']

POSTS = [
    ('post_doorway_w', -1.05, 4.62),
    ('post_doorway_e', 1.05, 4.62),
    ('post_convex_s', -5.55, -3.35),
    ('post_convex_n', -5.55, -0.65),
    ('post_wavy_s', 4.6, -3.75),
    ('post_wavy_n', 4.6, -0.25),
    ('post_concave_w', -2.4, -7.2),
    ('post_concave_e', 2.4, -7.2),
]

BOOTH = (1.95, 5.65)         # x0, z1 (the kiosk reaches the east wall x = 4 and the north wall z = 4.2)


def build():
    build_walls()
    build_floors_ceilings()
    build_convex()
    build_concave()
    build_wavy()
    flat_mirror('flat', 'silver_flat', FLAT_WALL, FLAT_N, FLAT_W, FLAT_Y[0], FLAT_Y[1])

    count = {}
    for (p, _, _), rn in zip(LIGHTS, LIGHT_ROOMS):
        count[rn] = count.get(rn, 0) + 1
        ceiling_lamp('lamp_%s_%d' % (rn, count[rn]), p[0], p[2])

    for name, x, z in POSTS:
        striped_post(name, x, z)
    # hall
    bench('bench_hall_west', -3.6, 3.55, 0.0, 1.8)
    pedestal_ball('ball_hall_nw', -4.3, -6.3, 'ball_red')
    pedestal_ball('ball_hall_ne', 4.3, -6.3, 'ball_blue')
    pedestal_ball('ball_hall_sw', -5.3, 2.9, 'ball_yellow', 0.22, 0.44, 1.0)
    # entrance
    ticket_booth(BOOTH[0], BOOTH[1], ROOMS['entrance'][1], ROOMS['entrance'][2])
    bench('bench_entrance_1', -3.55, 6.2, 90.0)
    bench('bench_entrance_2', -3.55, 8.5, 90.0)
    door_sign(ROOMS['entrance'][2])
    front_door(ROOMS['entrance'][3])


# --------------------------------------------------------------------------
# JSON, MTL, README
# --------------------------------------------------------------------------


CVX_APEX = (CVX_C[0] + CVX_R, CVX_C[1])         # x, z of the convex mirror's middle
WAVY_CX = WAVY_WALL[0] - WAVY_DEPTH             # x of the wavy mirror's mean plane
SPAWN = ((0.0, 1.7, 8.8), 0.0)                  # eye, yaw (looking -z through the doorway)

CAMERAS = [
    ('convex', (-3.2, 1.7, -1.5), (CVX_APEX[0], 1.3, CVX_APEX[1]),
     'the convex mirror from 2.3 m, 13 degrees off its axis'),
    ('concave', (0.0, 1.7, CCV_APEX_Z + 1.5 * CCV_R), (0.0, 1.3, CCV_APEX_Z),
     'the concave mirror from 1.5 R = 5.25 m, on its axis'),
    ('focus', (CCV_FOCUS[0], 1.7, CCV_FOCUS[1]), (0.0, 1.45, CCV_APEX_Z),
     'the eye on the concave mirror\'s focal line (R/2 = 1.75 m from it)'),
    ('wavy', (3.8, 1.7, -1.5), (WAVY_CX, 1.4, -2.0),
     'the wavy mirror from 2.1 m, 13.5 degrees off its normal'),
    ('grazing', (5.05, 1.7, 1.9), (WAVY_CX, 1.3, -2.0),
     'the wavy mirror 12 degrees from its mean plane'),
    ('entrance', (-0.4, 1.7, 9.5), (0.2, 1.4, -7.85),
     'the entrance (ticket booth, benches) looking through the doorway into the hall'),
]

TOUR = [((0.0, 1.7, 8.8), (0.0, 1.5, 4.1)),
        ((0.0, 1.7, 5.2), (0.0, 1.5, -4.0)),
        ((0.0, 1.7, 1.5), (0.0, 1.3, CCV_APEX_Z)),
        ((CCV_FOCUS[0], 1.7, CCV_FOCUS[1]), (0.0, 1.4, CCV_APEX_Z)),
        ((-3.2, 1.7, -2.6), (CVX_APEX[0], 1.3, CVX_APEX[1])),
        ((3.6, 1.7, -1.7), (WAVY_CX, 1.3, -2.0)),
        ((3.5, 1.7, 1.6), (FLAT_WALL[0], 1.4, FLAT_WALL[2]))]


def level_json():
    cams = {name: cam(e, a) for name, e, a, _ in CAMERAS}
    cams['tour'] = {'fov': 60, 'path': [{'eye': r4(e), 'at': r4(a)} for e, a in TOUR],
                    'seconds_per_point': 2}
    return {
        'name': 'Funhouse',
        'mesh': LEVEL + '.obj',
        'spawn': {'eye': r4(SPAWN[0]), 'yaw_deg': SPAWN[1], 'pitch_deg': 0},
        'ambient': [0.06, 0.06, 0.06],
        'background': [0, 0, 0],
        'lights': [{'position': r4(p), 'color': r4(c), 'intensity': i} for p, c, i in LIGHTS],
        'cameras': cams,
        'render': {'max_depth': 3},
    }


def write_mtl(path):
    write_materials(path, MATERIALS, ['Mirage level "Funhouse" -- generated by tools/gen_funhouse.py; do not edit.',
                                      'Kd linear; map_Kd textures are sRGB; mirrors: illum 3, reflectivity Ks.'],
                    tex_dir='textures/')


def v3(p, nd=2):
    return '(' + ', '.join('%.*f' % (nd, c) for c in p) + ')'


def readme():
    hall, ent = ROOMS['hall'], ROOMS['entrance']
    cx, cz = CCV_C
    L = []
    w = L.append
    w('# Funhouse')
    w('')
    w('A small funhouse you walk through in first person: an entrance room with a')
    w('ticket booth, and the **hall of curved mirrors** behind it, with a convex, a')
    w('concave and a wavy mirror (each a smooth curved portal with exact per-vertex')
    w('normals) and one planar mirror. Every file here, this README included, is')
    w('written by `tools/gen_funhouse.py` (Python 3, standard library only,')
    w('byte-identical on every run):')
    w('')
    w('```')
    w('python3 tools/gen_funhouse.py          # rewrites levels/funhouse/')
    w('python3 tools/check_funhouse.py        # checks the level (exit status 1 on a failure)')
    w('mirage check levels/funhouse/funhouse.json')
    w('mirage render levels/funhouse/funhouse.json --camera focus -o focus.png')
    w('```')
    w('')
    w('Don\'t edit the files by hand: change the generator and run it again.')
    w('')
    w('## Contents')
    w('')
    w('| file | what |')
    w('|---|---|')
    w('| `funhouse.json` | level: mesh, spawn, %d point lights, ambient 0.06, %d cameras, `render.max_depth` 3 |'
      % (len(LIGHTS), len(CAMERAS) + 1))
    w('| `funhouse.obj` | %d triangles in %d uniquely named groups (`g`) |' % (M.tris, len(M.groups)))
    w('| `funhouse.mtl` | %d materials: 4 mirrors (`illum 3`), the rest diffuse |' % len(MATERIALS))
    w('| `textures/*.png` | %s (8-bit RGB, procedural, tileable) |'
      % ', '.join('%s %d\u00b2' % (n, s) for n, _, s in TEXTURES))
    w('')
    w('## Conventions')
    w('')
    w('Metres, right-handed, y up. The floor top is at y = 0, the ceilings at')
    w('y = %.1f. The player is a cylinder of radius 0.25 m with the eye at 1.7 m.' % H)
    w('All walls, floors and ceilings are closed boxes; walls are 0.2 m thick and')
    w('reach 0.1 m into the floor and ceiling slabs. Every solid is wound')
    w('counter-clockwise seen from outside. Mirror sheets are single surfaces wound')
    w('counter-clockwise seen from their reflecting side; their `vn` are the exact')
    w('analytic normals of the surface and point to that side (into the hall).')
    w('')
    w('## Floor plan (interior sizes, between wall faces)')
    w('')
    w('| room | x | z | size | floor / walls |')
    w('|---|---|---|---|---|')
    w('| **entrance** | %g \u2026 %g | %g \u2026 %g | %g \u00d7 %g m | painted planks / harlequin diamonds |'
      % (ent[0], ent[1], ent[2], ent[3], ent[1] - ent[0], round(ent[3] - ent[2], 3)))
    w('| **hall of mirrors** | %g \u2026 %g | %g \u2026 %g | %g \u00d7 %g m | marble checker / red and cream stripes |'
      % (hall[0], hall[1], hall[2], hall[3], hall[1] - hall[0], hall[3] - hall[2]))
    w('')
    w('The entrance lies south of the hall (+z). They share the wall z = 4.1, with')
    w('a doorway x %g \u2026 %g (%.1f m wide), %.1f m tall, a stone threshold in it. The'
      % (DOOR[0], DOOR[1], DOOR[1] - DOOR[0], DOOR[2]))
    w('street door on the entrance\'s south wall is closed for good.')
    w('')
    w('A sketch (north up, not to scale):')
    w('')
    w('```')
    w('             x = -6      -4           0           4          6')
    w('   z = -8     +----------------[ concave mirror ]---------------+')
    w('              | red ball   post    (focus)    post   blue ball  |')
    w('              |                                                 |')
    w('   convex     )             (centre of curvature)               (   wavy')
    w('   z = -2     )                                                 (   z = -2')
    w('              |                                    posts        |')
    w('              | yellow ball  bench            [flat mirror]     |')
    w('   z = 4      +-----------+---------+ door +--------+-----------+')
    w('                          | bench    post   [booth] |')
    w('                          |                         |')
    w('                          | bench                   |')
    w('   z = 10                 +------ street door ------+')
    w('```')
    w('')
    w('## Mirrors (all `Kd 0.04`, `Ks 0.9`, `Ns 1000`, `illum 3`, one material each)')
    w('')
    w('Angles are measured in the xz plane from +x towards +z.')
    w('')
    w('- **`mirror_convex`** (material `silver_convex`): the outside of a vertical')
    w('  cylinder, a bulge in the west wall. Axis x = %g, z = %g; radius %g m; arc'
      % (CVX_C[0], CVX_C[1], CVX_R))
    w('  %g\u00b0 \u2026 %g\u00b0 (%g\u00b0, chord %.3f m); y %g \u2026 %g m. Its middle is at %s and'
      % (CVX_ARC[0], CVX_ARC[1], CVX_ARC[1] - CVX_ARC[0],
         2 * CVX_R * math.sin(math.radians((CVX_ARC[1] - CVX_ARC[0]) / 2)), CVX_Y[0], CVX_Y[1],
         v3((CVX_APEX[0], 0.5 * (CVX_Y[0] + CVX_Y[1]), CVX_APEX[1]))))
    w('  faces +x. Normal: (cos a, 0, sin a), outwards from the axis. %d segments \u00d7 %d rows,'
      % (CVX_SEG, CVX_ROWS))
    w('  %d triangles.' % (2 * CVX_SEG * CVX_ROWS))
    w('- **`mirror_concave`** (material `silver_concave`): the inside of a vertical')
    w('  cylinder set into the north wall. Axis (centre of curvature) x = %g, z = %g;' % (cx, cz))
    w('  radius R = %g m; arc %g\u00b0 \u2026 %g\u00b0 (%g\u00b0, chord %.2f m); y %g \u2026 %g m. Its middle is at'
      % (CCV_R, CCV_ARC[0], CCV_ARC[1], CCV_ARC[1] - CCV_ARC[0],
         2 * CCV_R * math.sin(math.radians((CCV_ARC[1] - CCV_ARC[0]) / 2)), CCV_Y[0], CCV_Y[1]))
    w('  %s, 15 cm in front of the wall; its axis of symmetry is the line x = 0.'
      % v3((0.0, 0.5 * (CCV_Y[0] + CCV_Y[1]), CCV_APEX_Z)))
    w('  Normal: -(cos a, 0, sin a), towards the axis. %d segments \u00d7 %d rows, %d triangles.'
      % (CCV_SEG, CCV_ROWS, 2 * CCV_SEG * CCV_ROWS))
    w('  **Focal line**: x = %g, z = %g (R/2 = %g m from the mirror), vertical, in the'
      % (CCV_FOCUS[0], CCV_FOCUS[1], CCV_R / 2))
    w('  open floor and more than 1 m from everything else. The camera `focus` puts')
    w('  the eye on it at 1.7 m; the centre of curvature (%g, %g) is also open floor.' % (cx, cz))
    w('- **`mirror_wavy`** (material `silver_wavy`): a %g \u00d7 %g m panel on the east'
      % (WAVY_W, WAVY_Y[1] - WAVY_Y[0]))
    w('  wall, y %g \u2026 %g m, centre %s, mean plane x = %g, facing -x. It is displaced'
      % (WAVY_Y[0], WAVY_Y[1], v3((WAVY_CX, 0.5 * (WAVY_Y[0] + WAVY_Y[1]), WAVY_WALL[2])), WAVY_CX))
    w('  along its normal by d = %g sin(2\u03c0\u00b7%g\u00b7u/%g) + %g sin(2\u03c0\u00b7(y - %g)/%g), u running'
      % (WAVY_AMP, WAVY_WAVES, WAVY_W, WAVY_VAMP, WAVY_Y[0], WAVY_Y[1] - WAVY_Y[0]))
    w('  0 \u2026 %g m along +z: %g waves across, amplitude %g cm, plus a weaker vertical'
      % (WAVY_W, WAVY_WAVES, WAVY_AMP * 100))
    w('  wave of %.1f cm. Normal: the normalised n - \u2202d/\u2202u r - \u2202d/\u2202y up (n = -x, r = +z). %d \u00d7 %d quads,'
      % (WAVY_VAMP * 100, WAVY_NU, WAVY_NV))
    w('  %d triangles.' % (2 * WAVY_NU * WAVY_NV))
    w('- **`mirror_flat`** (material `silver_flat`): a planar %g \u00d7 %g m rectangle'
      % (FLAT_W, FLAT_Y[1] - FLAT_Y[0]))
    w('  (2 triangles) on the hall side of the south wall, centre %s, normal -z;'
      % v3((FLAT_WALL[0], 0.5 * (FLAT_Y[0] + FLAT_Y[1]), FLAT_WALL[2] - 0.02)))
    w('  it faces the concave mirror across the hall and sees the wavy one.')
    w('')
    w('Nothing can be seen behind a mirror. The convex and concave mirrors are set')
    w('into floor-to-ceiling purple shells (`frame_convex`, `frame_concave`) that')
    w('fill the space between the cylinder, 5 mm behind the sheet, and the wall,')
    w('and their gold frames (annular bands) overlap each edge of the sheet by at')
    w('least 1 cm and stand 1.2 cm proud of it. The wavy mirror sits in a gold')
    w('box frame (`frame_wavy`) from 1 cm inside the wall to 1.2 cm in front of its')
    w('highest crest, with a purple panel behind the sheet; the flat one hangs')
    w('2 cm in front of the wall in a frame like the gallery\'s.')
    w('')
    w('## Props')
    w('')
    w('- %d barber-pole posts (red-and-white helix, brass ball): two flank the' % len(POSTS))
    w('  doorway on the entrance side, two stand by each curved mirror.')
    w('- Hall: three marble pedestals with red, blue and yellow balls, a bench.')
    w('- Entrance: a ticket booth (counter, window, roof, striped sign) in the')
    w('  north-east corner, its window facing the street door; two benches along')
    w('  the west wall; a sign ringed with glowing bulbs above the doorway; the')
    w('  closed street door.')
    w('')
    w('## Lights')
    w('')
    w('%d point lights at y = 2.8 m, `ambient` 0.06: four in the hall (intensity 7)' % len(LIGHTS))
    w('and two in the entrance (intensity 5), each under a glowing ceiling rose')
    w('(`lamp_*`, material with `Ke`).')
    w('')
    w('## Cameras')
    w('')
    w('| name | eye \u2192 at | shows |')
    w('|---|---|---|')
    yaw = SPAWN[1]
    w('| spawn | %s, yaw %g\u00b0 | the entrance, looking through the doorway |' % (v3(SPAWN[0]), yaw))
    for name, e, a, what in CAMERAS:
        w('| `%s` | %s \u2192 %s | %s |' % (name, v3(e), v3(a), what))
    w('| `tour` | %d points, 2 s each | entrance \u2192 doorway \u2192 concave mirror \u2192 its focus \u2192 convex \u2192 wavy \u2192 flat mirror |'
      % len(TOUR))
    w('')
    w('## Licence')
    w('')
    w('The same as the project: MIT. The generated files contain no third-party')
    w('material.')
    return '\n'.join(L) + '\n'


def main(argv):
    out = os.path.join(ROOT, 'levels', LEVEL)
    if len(argv) > 1:
        if len(argv) == 3 and argv[1] == '--out':
            out = argv[2]
        else:
            sys.stderr.write('usage: gen_funhouse.py [--out DIR]\n')
            return 2
    os.makedirs(os.path.join(out, 'textures'), exist_ok=True)
    build()
    M.write(os.path.join(out, LEVEL + '.obj'), LEVEL + '.mtl')
    write_mtl(os.path.join(out, LEVEL + '.mtl'))
    with open(os.path.join(out, LEVEL + '.json'), 'w', newline='\n') as f:
        json.dump(level_json(), f, indent=2)
        f.write('\n')
    with open(os.path.join(out, 'README.md'), 'w', newline='\n') as f:
        f.write(readme())
    used = {m['tex'] for m in MATERIALS.values() if m['tex']}
    for name, fn, size in TEXTURES:
        if name in used:
            write_png(os.path.join(out, 'textures', name + '.png'), size, size, fn(size))
    print('funhouse: %d triangles, %d groups, %d materials, %d lights, %d mirrors -> %s'
          % (M.tris, len(M.groups), len(MATERIALS), len(LIGHTS), len(MIRRORS), out))
    for mi in MIRRORS:
        print('  ' + json.dumps(mi, sort_keys=True))
    print('  concave focal line: x = %g, z = %g' % CCV_FOCUS)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
