#!/usr/bin/env python3
"""Generate the shipped level levels/gallery/ (DESIGN section 2).

Writes gallery.json, gallery.obj, gallery.mtl and textures/*.png (procedural,
encoded by tools/levelkit.py). levels/gallery/README.md is hand-written.

Standard library only; no randomness except a fixed-seed LCG and a fixed
integer hash, so two runs produce byte-identical files.

    python3 tools/gen_gallery.py            # writes levels/gallery/
    python3 tools/gen_gallery.py --out DIR  # writes elsewhere

Conventions: metres, right-handed, y up, floor at y = 0, ceiling at 3.0.
Every solid is a closed mesh wound counter-clockwise seen from outside;
every triangle is oriented against an explicit outward direction, so the
winding cannot depend on the order corners were listed in.
"""
import json
import math
import os
import sys
from levelkit import write_mtl as write_materials
from levelkit import (Mesh, Solids, FBM, IDENT, LCG, PNoise, add, cam, dot, ihash, mat_apply,
                      mat_mul, mul, norm, place, r4, rot_x, rot_y, rot_z, write_png, yaw_towards)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# --------------------------------------------------------------------------
# procedural textures
# --------------------------------------------------------------------------


def tex_parquet(n=512):
    """8 rows of planks (each 1/8 of the tile), staggered butt joints.
    Tile = 1.6 m -> planks 0.2 m x 0.8 m."""
    grain = FBM(2, 16, 4, 11)
    fine = PNoise(64, 256, 12)
    rows = []
    for j in range(n):
        v = j / n
        row_i = j * 8 // n
        vy = (j * 8 % n) / n          # 0..1 across the plank
        off = ((row_i * 5) % 8) / 8.0
        line = []
        for i in range(n):
            u = i / n
            uu = (u + off) % 1.0
            plank = int(uu * 2)       # two planks per row per tile
            pid = row_i * 2 + plank
            tone = 0.82 + 0.3 * ihash(pid, 3, 5)
            g = grain.at(u + 0.37 * pid, v)
            rings = 0.5 + 0.5 * math.sin(2 * math.pi * (vy * 3.0 + 6.0 * g + pid * 0.31))
            f = 0.93 + 0.14 * fine.at(u, v)
            k = tone * f * (0.82 + 0.22 * rings)
            r, gg, b = 0.62 * k, 0.40 * k, 0.22 * k
            # seams: long edges and butt joints
            edge_v = min(vy, 1 - vy) * (n / 8)
            edge_u = min((uu * 2) % 1.0, 1 - (uu * 2) % 1.0) * (n / 2)
            if edge_v < 1.0 or edge_u < 1.0:
                r, gg, b = r * 0.45, gg * 0.45, b * 0.45
            line.append((r, gg, b))
        rows.append(line)
    return rows


def tex_checker(n=512):
    """4 x 4 marble tiles, alternating white / black, thin grout.
    Tile = 2 m -> 0.5 m tiles."""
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


def tex_brick(n=512):
    """16 courses x 4 bricks per tile row, running bond. Tile = 1 m."""
    speck = PNoise(128, 128, 41)
    cloud = FBM(8, 8, 3, 42)
    ch = n // 16
    bw = n // 4
    rows = []
    for j in range(n):
        v = j / n
        course = j // ch
        jj = j % ch
        off = (bw // 2) if course % 2 else 0
        line = []
        for i in range(n):
            u = i / n
            ii = (i + off) % n
            bid = (ii // bw) + 4 * course
            bi = ii % bw
            if jj < 3 or bi < 3:
                k = 0.62 + 0.1 * speck.at(u, v)
                px = (k, k * 0.97, k * 0.9)
            else:
                tone = 0.78 + 0.35 * ihash(bid, 7, 43)
                k = tone * (0.85 + 0.25 * cloud.at(u, v)) * (0.9 + 0.2 * speck.at(u, v))
                px = (0.58 * k, 0.27 * k, 0.18 * k)
            line.append(px)
        rows.append(line)
    return rows


def tex_wallpaper(n=256):
    """Deep green stripes with small gold diamonds. Tile = 1 m."""
    cloud = FBM(4, 4, 3, 51)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            su = (u * 4) % 1.0
            c = 0.92 + 0.12 * cloud.at(u, v)
            if su < 0.5:
                px = (0.15 * c, 0.27 * c, 0.19 * c)
            else:
                px = (0.20 * c, 0.34 * c, 0.24 * c)
            if abs(su - 0.5) < 0.012 or su < 0.012 or su > 0.988:
                px = (0.55 * c, 0.45 * c, 0.22 * c)
            # diamond motif centred in the light stripe, 8 per tile height
            du = abs(su - 0.75) * 4
            dv = abs(((v * 8) % 1.0) - 0.5) * 2
            if du + dv < 0.42:
                px = (0.62 * c, 0.50 * c, 0.24 * c)
            line.append(px)
        rows.append(line)
    return rows


def tex_carpet(n=256):
    """Red carpet with a diamond lattice and gold dots. Tile = 1 m."""
    fib = PNoise(128, 128, 61)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            f = 0.85 + 0.3 * fib.at(u, v)
            a = (u * 4 + v * 4) % 1.0
            b = (u * 4 - v * 4) % 1.0
            lat = min(a, 1 - a, b, 1 - b)
            if lat < 0.06:
                px = (0.55 * f, 0.40 * f, 0.15 * f)
            elif lat < 0.12:
                px = (0.18 * f, 0.04 * f, 0.05 * f)
            else:
                px = (0.46 * f, 0.08 * f, 0.08 * f)
            cu = abs(((u * 4) % 1.0) - 0.5)
            cv = abs(((v * 4) % 1.0) - 0.5)
            if cu * cu + cv * cv < 0.01:
                px = (0.62 * f, 0.48 * f, 0.18 * f)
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


def tex_terracotta(n=256):
    """2 x 2 square tiles with light grout. Tile = 0.6 m -> 0.3 m tiles."""
    cloud = FBM(4, 4, 4, 81)
    speck = PNoise(64, 64, 82)
    t = n // 2
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            gi, gj = i % t, j % t
            if gi < 3 or gj < 3:
                k = 0.7 + 0.08 * speck.at(u, v)
                px = (k, k * 0.96, k * 0.88)
            else:
                tid = (i // t) + 2 * (j // t)
                tone = 0.85 + 0.25 * ihash(tid, 1, 83)
                k = tone * (0.85 + 0.25 * cloud.at(u, v)) * (0.94 + 0.1 * speck.at(u, v))
                px = (0.72 * k, 0.38 * k, 0.22 * k)
            line.append(px)
        rows.append(line)
    return rows


TEXTURES = [
    ('parquet', tex_parquet, 512),
    ('checker_marble', tex_checker, 512),
    ('plaster', tex_plaster, 256),
    ('brick', tex_brick, 512),
    ('wallpaper', tex_wallpaper, 256),
    ('carpet', tex_carpet, 256),
    ('wood', tex_wood, 256),
    ('terracotta', tex_terracotta, 256),
]

# --------------------------------------------------------------------------
# materials: name -> dict(Kd, Ks, Ns, Ke, illum, tex, scale [m per repeat])
# --------------------------------------------------------------------------

MATERIALS = {}


def material(name, kd, ks=None, ns=None, tex=None, scale=1.0, ke=None, illum=2):
    MATERIALS[name] = dict(kd=kd, ks=ks, ns=ns, tex=tex, scale=scale, ke=ke, illum=illum)


# floors
material('floor_parquet', (1.0, 1.0, 1.0), (0.06, 0.06, 0.06), 40, 'parquet', 1.6)
material('floor_checker', (1.0, 1.0, 1.0), (0.25, 0.25, 0.25), 90, 'checker_marble', 2.0)
material('floor_carpet', (1.0, 1.0, 1.0), None, None, 'carpet', 1.0)
material('floor_terracotta', (1.0, 1.0, 1.0), (0.05, 0.05, 0.05), 20, 'terracotta', 0.6)
material('rug', (0.9, 0.9, 0.9), None, None, 'carpet', 0.8)
material('threshold_stone', (0.42, 0.40, 0.36), (0.05, 0.05, 0.05), 30)
# walls and ceilings
material('wall_plaster_warm', (0.95, 0.86, 0.72), None, None, 'plaster', 1.0)
material('wall_plaster_blue', (0.70, 0.80, 0.92), None, None, 'plaster', 1.0)
material('wall_wallpaper', (1.0, 1.0, 1.0), None, None, 'wallpaper', 1.0)
material('wall_brick', (1.0, 1.0, 1.0), None, None, 'brick', 1.0)
material('wall_exterior', (0.6, 0.6, 0.6), None, None, 'plaster', 2.0)
material('trim_white', (0.85, 0.84, 0.80), (0.08, 0.08, 0.08), 40)
material('ceiling_plaster', (0.75, 0.75, 0.75), None, None, 'plaster', 1.5)
# woods and furniture
material('wood_light', (1.0, 1.0, 1.0), (0.08, 0.08, 0.08), 40, 'wood', 1.0)
material('wood_dark', (0.45, 0.40, 0.38), (0.1, 0.1, 0.1), 50, 'wood', 1.0)
material('wood_door', (0.75, 0.65, 0.58), (0.06, 0.06, 0.06), 30, 'wood', 1.2)
material('frame_wood', (0.10, 0.06, 0.035), (0.12, 0.12, 0.12), 60)
material('fabric_red', (0.45, 0.07, 0.06), None, None)
material('fabric_green', (0.10, 0.28, 0.14), None, None)
material('fabric_cream', (0.70, 0.64, 0.52), None, None)
material('leather_brown', (0.25, 0.12, 0.05), (0.15, 0.15, 0.15), 30)
material('marble_white', (0.82, 0.80, 0.76), (0.2, 0.2, 0.2), 60)
material('marble_grey', (0.45, 0.45, 0.47), (0.2, 0.2, 0.2), 60)
material('brass', (0.45, 0.32, 0.10), (0.6, 0.5, 0.3), 80)
material('iron_black', (0.03, 0.03, 0.03), (0.1, 0.1, 0.1), 30)
material('bark', (0.20, 0.12, 0.06), None, None)
material('embers', (0.2, 0.05, 0.0), None, None, ke=(0.9, 0.3, 0.04))
material('lamp_glow', (0.9, 0.9, 0.88), None, None, ke=(1.0, 0.95, 0.85))
material('terracotta_pot', (0.55, 0.25, 0.12), (0.05, 0.05, 0.05), 20)
material('ceramic_blue', (0.08, 0.16, 0.45), (0.5, 0.5, 0.5), 100)
material('ceramic_white', (0.80, 0.80, 0.78), (0.5, 0.5, 0.5), 100)
material('soil', (0.10, 0.07, 0.04), None, None)
material('leaf_green', (0.10, 0.32, 0.07), (0.05, 0.05, 0.05), 20)
material('leaf_dark', (0.05, 0.20, 0.05), (0.05, 0.05, 0.05), 20)
material('globe_blue', (0.08, 0.22, 0.50), (0.3, 0.3, 0.3), 60)
material('sculpture_silver', (0.55, 0.56, 0.58), (0.5, 0.5, 0.5), 120)
material('sculpture_bronze', (0.35, 0.20, 0.08), (0.5, 0.4, 0.3), 90)
material('sculpture_red', (0.50, 0.06, 0.05), (0.4, 0.4, 0.4), 100)
for _i, _c in enumerate([(0.40, 0.06, 0.05), (0.06, 0.14, 0.35), (0.08, 0.28, 0.10),
                         (0.45, 0.33, 0.10), (0.22, 0.10, 0.20), (0.55, 0.50, 0.40)]):
    material('book_%d' % (_i + 1), _c, None, None)
# mirrors (planar only in this level)
material('mirror_clear', (0.05, 0.05, 0.05), (0.9, 0.9, 0.9), 1000, illum=3)
material('mirror_cool', (0.05, 0.05, 0.05), (0.85, 0.9, 0.95), 1000, illum=3)
material('mirror_warm', (0.05, 0.05, 0.05), (0.92, 0.9, 0.85), 1000, illum=3)

# --------------------------------------------------------------------------
# OBJ builder
# --------------------------------------------------------------------------


M = Mesh('Gallery', 'tools/gen_gallery.py', MATERIALS)
SOLIDS = Solids(M)
# The solids of this level's mesh, under the names the builders use.
planar_uv, textured, flat_quad, box, grid_slab, lathe, cylinder, sphere = (
    SOLIDS.planar_uv,
    SOLIDS.textured,
    SOLIDS.flat_quad,
    SOLIDS.box,
    SOLIDS.grid_slab,
    SOLIDS.lathe,
    SOLIDS.cylinder,
    SOLIDS.sphere)


def torus(mat, R, r, centre, m=IDENT, su=48, sv=24):
    def P(u, v):
        return add(mat_apply(m, ((R + r * math.cos(v)) * math.cos(u), r * math.sin(v),
                                 (R + r * math.cos(v)) * math.sin(u))), centre)

    def N(u, v):
        return mat_apply(m, (math.cos(v) * math.cos(u), math.sin(v), math.cos(v) * math.sin(u)))

    for i in range(su):
        u0, u1 = 2 * math.pi * i / su, 2 * math.pi * (i + 1) / su
        for j in range(sv):
            v0, v1 = 2 * math.pi * j / sv, 2 * math.pi * (j + 1) / sv
            out = N(0.5 * (u0 + u1), 0.5 * (v0 + v1))
            M.quad(mat, (P(u0, v0), P(u1, v0), P(u1, v1), P(u0, v1)), out, None,
                   (N(u0, v0), N(u1, v0), N(u1, v1), N(u0, v1)))


# --------------------------------------------------------------------------
# floor plan
# --------------------------------------------------------------------------

T = 0.2            # wall thickness
H = 3.0            # ceiling height
WALL_Y = (-0.1, H + 0.1)   # walls reach into the floor and ceiling slabs

# interior rectangles (x0, x1, z0, z1), between wall faces
ROOMS = {
    'hall': (-6.9, 6.9, -0.9, 6.9),
    'corridor': (-3.5, 3.5, -3.1, -1.1),
    'library': (-6.9, -0.1, -9.9, -3.3),
    'study': (0.1, 6.9, -9.9, -3.3),
}
FLOOR_MAT = {'hall': 'floor_parquet', 'corridor': 'floor_checker',
             'library': 'floor_carpet', 'study': 'floor_terracotta'}
WALL_MAT = {'hall': 'wall_plaster_warm', 'corridor': 'wall_brick',
            'library': 'wall_wallpaper', 'study': 'wall_plaster_blue'}
BUILDING = (-7.1, 7.1, -10.1, 7.1)

# walls: name, axis ('x': runs along x at z = c; 'z': runs along z at x = c),
# c, extent (a, b) (walls that butt into another reach 1 cm into it),
# openings [(lo, hi, top)]. Each wall is split into separate boxes wherever
# another wall meets it, so every face lies in one room (one material).
# The two blocks x in +-[3.7, 6.9], z in [-3.1, -1.1] beyond the ends of the
# mirror corridor are closed service voids (never visible from inside).
WALLS = [
    ('wall_north', 'x', -10.0, (-7.1, 7.1), []),
    ('wall_south', 'x', 7.0, (-7.1, 7.1), []),
    ('wall_west', 'z', -7.0, (-9.91, 6.91), []),
    ('wall_east', 'z', 7.0, (-9.91, 6.91), []),
    ('wall_corridor_north', 'x', -3.2, (-6.91, 6.91), [(-2.9, -1.7, 2.3), (1.6, 2.7, 2.2)]),
    ('wall_corridor_south', 'x', -1.0, (-6.91, 6.91), [(-0.8, 0.8, 2.3)]),
    ('wall_corridor_west_end', 'z', -3.6, (-3.11, -1.09), []),
    ('wall_corridor_east_end', 'z', 3.6, (-3.11, -1.09), []),
    ('wall_library_study', 'z', 0.0, (-9.91, -3.29), [(-7.6, -6.4, 2.3)]),
]


def wall_breaks(axis, c, a, b):
    """Centre lines of the perpendicular walls that meet this one inside it."""
    out = []
    for _, ax2, c2, (a2, b2), _ in WALLS:
        if ax2 != axis and a2 - T <= c <= b2 + T and c2 - T / 2 > a + 1e-6 and c2 + T / 2 < b - 1e-6:
            out.append(c2)
    return out


def room_at(x, z):
    for name, (x0, x1, z0, z1) in ROOMS.items():
        if x0 <= x <= x1 and z0 <= z <= z1:
            return name
    return None


def wall_face_mat(c, n):
    if abs(n[1]) > 0.5:
        return 'trim_white'
    p = add(c, mul(n, 0.05))
    x0, x1, z0, z1 = BUILDING
    if not (x0 < p[0] < x1 and z0 < p[2] < z1):
        return 'wall_exterior'
    r = room_at(p[0], p[2])
    return WALL_MAT[r] if r else 'trim_white'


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
    # thresholds: the floor inside each doorway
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
        # cut the slab where doorway thresholds meet it, so they share edges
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
# mirrors
# --------------------------------------------------------------------------

MIRRORS = []       # for the report / README


def mirror(name, mat, wall_point, n, width, y0, y1, frame=0.06):
    """A planar mirror hung 2 cm in front of the wall face through
    wall_point with inward normal n (horizontal), centred on wall_point
    horizontally, spanning y0..y1. Its frame (group frame_<name>) is four
    boxes from 1 cm inside the wall to 1 cm proud of the glass, overlapping
    the glass edge by 1 cm, so the gap behind the glass is sealed."""
    n = norm(n)
    r = (n[2], 0.0, -n[0])                     # up x n: right, seen from the front
    rows = ((r[0], 0.0, n[0]), (r[1], 1.0, n[1]), (r[2], 0.0, n[2]))   # columns r, up, n
    t = (wall_point[0], 0.0, wall_point[2])
    hw = width / 2
    ov = 0.01
    M.group('mirror_' + name)
    pts = [add(mat_apply(rows, p), t) for p in
           ((-hw, y0, 0.02), (hw, y0, 0.02), (hw, y1, 0.02), (-hw, y1, 0.02))]
    M.quad(mat, pts, n)
    M.group('frame_' + name)
    d0, d1 = -0.01, 0.03
    box('frame_wood', (-hw - frame, y0 - frame, d0), (hw + frame, y0 + ov, d1), rows, t)
    box('frame_wood', (-hw - frame, y1 - ov, d0), (hw + frame, y1 + frame, d1), rows, t)
    box('frame_wood', (-hw - frame, y0 + ov, d0), (-hw + ov, y1 - ov, d1), rows, t)
    box('frame_wood', (hw - ov, y0 + ov, d0), (hw + frame, y1 - ov, d1), rows, t)
    plane_d = dot(n, add(t, mul(n, 0.02)))
    MIRRORS.append(dict(group='mirror_' + name, frame='frame_' + name, material=mat,
                        centre=[round(c, 4) for c in add(t, add(mul(n, 0.02), (0, (y0 + y1) / 2, 0)))],
                        normal=[round(c, 4) for c in n], plane_d=round(plane_d, 4),
                        width=width, height=round(y1 - y0, 4), bottom=y0))


# --------------------------------------------------------------------------
# furniture (each piece its own group)
# --------------------------------------------------------------------------


def table_round(name, x, z, r, h=0.75, top='wood_light', base='frame_wood', seg=24):
    M.group(name)
    t = (x, 0.0, z)
    lathe(base, [(0, 0), (0.28 * r + 0.1, 0), (0.28 * r + 0.1, 0.03), (0.12, 0.06), (0.05, 0.12),
                 (0.045, h - 0.12), (0.09, h - 0.05), (0, h - 0.05)], seg, IDENT, t)
    if textured(top):
        round_top_prism(top, r, h, t, seg)
    else:
        lathe(top, [(0, h - 0.05), (r - 0.02, h - 0.05), (r, h - 0.035), (r, h - 0.015),
                    (r - 0.02, h), (0, h)], seg, IDENT, t)


def round_top_prism(top, r, h, t, seg):
    """Textured round table top: a flat-shaded prism with planar UVs."""
    ring = [(t[0] + r * math.cos(2 * math.pi * s / seg), t[2] + r * math.sin(2 * math.pi * s / seg))
            for s in range(seg)]
    y0, y1 = h - 0.05, h

    def uv(p):
        return planar_uv(top, p, (0, 1, 0))

    for s in range(seg):
        (ax, az), (bx, bz) = ring[s], ring[(s + 1) % seg]
        mx, mz = 0.5 * (ax + bx) - t[0], 0.5 * (az + bz) - t[2]
        flat_quad(top, [(ax, y0, az), (bx, y0, bz), (bx, y1, bz), (ax, y1, az)], (mx, 0.0, mz))
        c1, a1, b1 = (t[0], y1, t[2]), (ax, y1, az), (bx, y1, bz)
        M.tri(top, (c1, a1, b1), (0, 1, 0), (uv(c1), uv(a1), uv(b1)))
        c0, a0, b0 = (t[0], y0, t[2]), (ax, y0, az), (bx, y0, bz)
        M.tri(top, (c0, a0, b0), (0, -1, 0), (uv(c0), uv(a0), uv(b0)))


def chair(name, x, z, yaw, seat='leather_brown', wood='wood_dark'):
    """Front (where the sitter looks) is local +z."""
    m, t = place(x, z, yaw)
    M.group(name)
    w, d, sh = 0.44, 0.44, 0.46
    box(seat, (-w / 2, sh - 0.05, -d / 2), (w / 2, sh, d / 2), m, t)
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (w / 2 - 0.025), sz * (d / 2 - 0.025)
            box(wood, (cx - 0.02, 0.0, cz - 0.02), (cx + 0.02, sh - 0.05, cz + 0.02), m, t)
    for sx in (-1, 1):
        cx = sx * (w / 2 - 0.025)
        box(wood, (cx - 0.02, sh, -d / 2 + 0.005), (cx + 0.02, 0.95, -d / 2 + 0.045), m, t)
    box(wood, (-w / 2 + 0.045, 0.62, -d / 2 + 0.01), (w / 2 - 0.045, 0.9, -d / 2 + 0.04), m, t)


def sofa(name, x, z, yaw, width=2.1, fabric='fabric_red'):
    """Front local +z; back at -z; depth 0.85."""
    m, t = place(x, z, yaw)
    M.group(name)
    d = 0.85
    hw = width / 2
    box(fabric, (-hw + 0.15, 0.12, -d / 2), (hw - 0.15, 0.40, d / 2), m, t)          # base
    box(fabric, (-hw + 0.15, 0.40, -d / 2), (hw - 0.15, 0.88, -d / 2 + 0.2), m, t)   # back
    cw = (width - 0.3) / 2
    for k in range(2):                                                              # cushions
        x0 = -hw + 0.15 + k * cw
        box(fabric, (x0 + 0.01, 0.40, -d / 2 + 0.2), (x0 + cw - 0.01, 0.52, d / 2 - 0.02), m, t)
    for sx in (-1, 1):                                                              # arms
        x0 = sx * hw - (0.15 if sx > 0 else 0)
        box(fabric, (x0, 0.12, -d / 2), (x0 + 0.15, 0.58, d / 2), m, t)
        # rolled arm top: a cylinder along local z
        rm = mat_mul(m, rot_x(90))
        cyl_t = add(t, mat_apply(m, (x0 + 0.075, 0.58, 0)))
        cylinder(fabric, 0.085, -d / 2 + 0.005, d / 2 - 0.005, 16, rm, cyl_t)
    for sx in (-1, 1):                                                              # feet
        for sz in (-1, 1):
            ft = add(t, mat_apply(m, (sx * (hw - 0.1), 0, sz * (d / 2 - 0.1))))
            lathe('frame_wood',
                  [(0, 0), (0.03, 0), (0.04, 0.12), (0, 0.12)], 12, IDENT, ft)


def armchair(name, x, z, yaw, fabric='fabric_green'):
    sofa(name, x, z, yaw, width=0.95, fabric=fabric)


def bench(name, x, z, yaw, length=1.6):
    """A gallery bench: upholstered top on two wooden end frames."""
    m, t = place(x, z, yaw)
    M.group(name)
    hl = length / 2
    box('leather_brown', (-hl, 0.38, -0.22), (hl, 0.46, 0.22), m, t)
    for sx in (-1, 1):
        cx = sx * (hl - 0.12)
        box('wood_dark', (cx - 0.03, 0.0, -0.2), (cx + 0.03, 0.38, 0.2), m, t)
    box('wood_dark', (-hl + 0.15, 0.12, -0.02), (hl - 0.15, 0.18, 0.02), m, t)


def bookshelf(name, x, z, yaw, seed, width=1.8, height=2.2, depth=0.38):
    """Front local +z, back against a wall at local z = -depth/2."""
    m, t = place(x, z, yaw)
    M.group(name)
    hw, hd = width / 2, depth / 2
    th = 0.025
    wd = 'wood_dark'
    box(wd, (-hw, 0.0, -hd - 0.01), (-hw + th, height, hd), m, t)             # sides (into the wall)
    box(wd, (hw - th, 0.0, -hd - 0.01), (hw, height, hd), m, t)
    box(wd, (-hw + th, height - th, -hd - 0.01), (hw - th, height, hd), m, t)  # top
    box(wd, (-hw + th, 0.0, -hd - 0.01), (hw - th, 0.08, hd), m, t)           # plinth
    box(wd, (-hw + th, 0.08, -hd - 0.01), (hw - th, height - th, -hd + 0.01), m, t)   # back
    nshelf = 5
    gap = (height - th - 0.08) / nshelf
    rng = LCG(seed)
    for s in range(nshelf):
        yb = 0.08 + s * gap
        if s > 0:
            box(wd, (-hw + th, yb - th, -hd + 0.01), (hw - th, yb, hd), m, t)
        # books on this shelf
        xcur = -hw + th + 0.02
        while True:
            bw = rng.uniform(0.04, 0.08)
            if xcur + bw > hw - th - 0.02:
                break
            if rng.next() < 0.08:          # a gap now and then
                xcur += rng.uniform(0.06, 0.16)
                continue
            bh = min(gap - th - 0.03, rng.uniform(0.18, 0.30))
            bd = rng.uniform(0.20, 0.28)
            mat = 'book_%d' % (1 + int(rng.next() * 6) % 6)
            box(mat, (xcur, yb, -hd + 0.02), (xcur + bw, yb + bh, -hd + 0.02 + bd), m, t)
            xcur += bw + 0.002


def column(name, x, z):
    """Classical column: square plinth and abacus (boxes), turned base,
    entasis shaft and capital (lathe, 32 segments)."""
    M.group(name)
    t = (x, 0.0, z)
    box('marble_white', (x - 0.3, 0.0, z - 0.3), (x + 0.3, 0.12, z + 0.3))
    prof = [(0, 0.12), (0.27, 0.12), (0.27, 0.16), (0.25, 0.19), (0.25, 0.21), (0.23, 0.24),
            (0.215, 0.26), (0.215, 0.28)]
    ys = [0.28 + (2.50 - 0.28) * k / 5 for k in range(6)]
    for yk in ys[1:]:
        u = (yk - 0.28) / (2.50 - 0.28)
        prof.append((0.215 - 0.035 * u * u, yk))
    prof += [(0.2, 2.53), (0.22, 2.56), (0.22, 2.58), (0.25, 2.66), (0.29, 2.76),
             (0.29, 2.80), (0, 2.80)]
    lathe('marble_white', prof, 28, IDENT, t)
    box('marble_white', (x - 0.32, 2.80, z - 0.32), (x + 0.32, 3.02, z + 0.32))


def pedestal(name, x, z, w=0.45, h=1.0, mat='marble_grey'):
    M.group(name)
    box(mat, (x - w / 2 - 0.04, 0.0, z - w / 2 - 0.04), (x + w / 2 + 0.04, 0.08, z + w / 2 + 0.04))
    box(mat, (x - w / 2, 0.08, z - w / 2), (x + w / 2, h - 0.05, z + w / 2))
    box(mat, (x - w / 2 - 0.03, h - 0.05, z - w / 2 - 0.03), (x + w / 2 + 0.03, h, z + w / 2 + 0.03))


def pot_plant(name, x, z, scale=1.0, seed=1, seg=24, leaf_seg=14, leaves=3):
    """Terracotta pot (turned, hollow rim, soil inside) with a short trunk
    and a few overlapping foliage spheres."""
    M.group(name)
    s = scale
    t = (x, 0.0, z)
    lathe('terracotta_pot', [(0, 0), (0.16 * s, 0), (0.18 * s, 0.02 * s), (0.24 * s, 0.38 * s),
                             (0.27 * s, 0.40 * s), (0.27 * s, 0.45 * s), (0.24 * s, 0.45 * s),
                             (0.22 * s, 0.40 * s)], seg, IDENT, t)
    # the soil closes the hollow top of the pot
    lathe('soil', [(0.22 * s, 0.40 * s), (0, 0.40 * s)], seg, IDENT, t)
    cylinder('bark', 0.03 * s, 0.39 * s, 0.75 * s, 12, IDENT, t)
    rng = LCG(seed)
    for k in range(leaves):
        a = 2 * math.pi * (k / float(leaves) + rng.uniform(-0.05, 0.05))
        rr = 0.12 * s
        c = (x + rr * math.cos(a), (0.82 + 0.12 * k) * s + rng.uniform(-0.03, 0.03) * s,
             z + rr * math.sin(a))
        sphere('leaf_green' if k % 2 == 0 else 'leaf_dark', (0.2 - 0.02 * k) * s, c,
               leaf_seg, leaf_seg // 2)


def vase(name, x, y, z, mat='ceramic_blue', s=1.0):
    M.group(name)
    prof = [(0, 0), (0.06 * s, 0), (0.09 * s, 0.04 * s), (0.11 * s, 0.12 * s), (0.10 * s, 0.20 * s),
            (0.06 * s, 0.27 * s), (0.045 * s, 0.32 * s), (0.055 * s, 0.36 * s), (0.045 * s, 0.36 * s),
            (0.035 * s, 0.33 * s), (0, 0.33 * s)]
    lathe(mat, prof, 24, IDENT, (x, y, z))


def globe(name, x, z):
    M.group(name)
    t = (x, 0.0, z)
    lathe('frame_wood',
          [(0, 0), (0.22, 0), (0.22, 0.03), (0.06, 0.06), (0.035, 0.12), (0.035, 0.62),
           (0.06, 0.66), (0, 0.66)], 24, IDENT, t)
    c = (x, 0.96, z)
    tilt = rot_z(23.5)
    sphere('globe_blue', 0.26, c, 24, 12, tilt)
    torus('brass', 0.285, 0.012, c, mat_mul(tilt, rot_x(90)), 40, 6)
    # axle linking the ring's foot to the stand
    cylinder('brass', 0.012, 0.655, 0.685, 12, IDENT, t)


def floor_lamp(name, x, z):
    M.group(name)
    t = (x, 0.0, z)
    lathe('brass', [(0, 0), (0.16, 0), (0.16, 0.02), (0.05, 0.05), (0, 0.05)], 32, IDENT, t)
    cylinder('brass', 0.015, 0.05, 1.45, 12, IDENT, t)
    lathe('fabric_cream', [(0, 1.45), (0.22, 1.45), (0.14, 1.72), (0, 1.72)], 32, IDENT, t)


def desk_lamp(name, x, y, z):
    M.group(name)
    t = (x, y, z)
    lathe('brass', [(0, 0), (0.08, 0), (0.08, 0.015), (0.03, 0.03), (0, 0.03)], 24, IDENT, t)
    cylinder('brass', 0.01, 0.03, 0.38, 12, IDENT, t)
    lathe('fabric_green', [(0, 0.32), (0.13, 0.32), (0.08, 0.46), (0, 0.46)], 24, IDENT, t)


def ceiling_lamp(name, x, z):
    """A glowing rose on the ceiling above the point light (never around it,
    so the lamp casts no shadow)."""
    M.group(name)
    lathe('lamp_glow', [(0, 2.9), (0.16, 2.9), (0.19, 2.94), (0.19, 3.02), (0, 3.02)], 24,
          IDENT, (x, 0.0, z))


def sideboard(name, x, z, yaw, w=2.0, d=0.42, h=0.85):
    m, t = place(x, z, yaw)
    M.group(name)
    box('wood_dark', (-w / 2, 0.06, -d / 2 - 0.01), (w / 2, h - 0.03, d / 2), m, t)
    box('wood_light', (-w / 2 - 0.02, h - 0.03, -d / 2 - 0.01), (w / 2 + 0.02, h, d / 2 + 0.02), m, t)
    box('wood_dark', (-w / 2 + 0.03, 0.0, -d / 2 + 0.03), (w / 2 - 0.03, 0.06, d / 2 - 0.03), m, t)
    nd = 4
    dw = (w - 0.08) / nd
    for k in range(nd):       # door fronts
        x0 = -w / 2 + 0.04 + k * dw
        box('wood_light', (x0 + 0.01, 0.12, d / 2), (x0 + dw - 0.01, h - 0.09, d / 2 + 0.015), m, t)
        kt = add(t, mat_apply(m, (x0 + (dw - 0.08 if k % 2 == 0 else 0.08), 0.5, d / 2 + 0.015)))
        cylinder('brass', 0.012, 0.0, 0.025, 12, mat_mul(m, rot_x(90)), kt)


def desk(name, x, z, yaw):
    m, t = place(x, z, yaw)
    M.group(name)
    w, d, h = 1.7, 0.75, 0.76
    box('wood_light', (-w / 2, h - 0.04, -d / 2), (w / 2, h, d / 2), m, t)
    for sx in (-1, 1):      # pedestals of drawers
        x0 = sx * (w / 2 - 0.02) - (0.42 if sx > 0 else 0)
        box('wood_dark', (x0, 0.0, -d / 2 + 0.02), (x0 + 0.42, h - 0.04, d / 2 - 0.02), m, t)
        for k in range(3):
            y0 = 0.06 + k * 0.22
            box('wood_light', (x0 + 0.02, y0, d / 2 - 0.02), (x0 + 0.40, y0 + 0.2, d / 2), m, t)
    box('wood_dark', (-w / 2 + 0.44, h - 0.3, -d / 2 + 0.02), (w / 2 - 0.44, h - 0.04, -d / 2 + 0.04), m, t)


def fireplace(x, zwall):
    """Chimney breast (brick) on the north wall of the library with a
    mirror above the mantel."""
    z = zwall + 0.4           # front of the breast
    M.group('chimney_library')
    box(lambda c, n: 'wall_brick', (x - 1.0, -0.05, zwall - 0.01), (x + 1.0, H + 0.05, z))
    M.group('fireplace_library')
    box('marble_white', (x - 0.8, 0.0, z - 0.01), (x - 0.55, 1.12, z + 0.08))
    box('marble_white', (x + 0.55, 0.0, z - 0.01), (x + 0.8, 1.12, z + 0.08))
    box('marble_white', (x - 0.55, 0.92, z - 0.01), (x + 0.55, 1.12, z + 0.08))
    box('wood_dark', (x - 0.95, 1.12, z - 0.01), (x + 0.95, 1.2, z + 0.2))          # mantel shelf
    box('iron_black', (x - 0.55, 0.0, z - 0.01), (x + 0.55, 0.92, z + 0.005))        # firebox
    M.group('hearth_library')
    box('marble_grey', (x - 1.05, -0.02, z), (x + 1.05, 0.04, z + 0.55))
    M.group('logs_library')
    # three logs lying on the hearth (they sink 5 mm into it and into each other)
    for k, (dz, yc, rr) in enumerate(((-0.06, 0.10, 0.065), (0.07, 0.10, 0.065), (0.0, 0.205, 0.06))):
        cylinder('bark', rr, -0.32, 0.32, 24, mat_mul(rot_y(8 * (k - 1)), rot_z(90)),
                 (x, yc, z + 0.2 + dz))
    box('embers', (x - 0.3, 0.04, z + 0.08), (x + 0.3, 0.06, z + 0.34))


# --------------------------------------------------------------------------
# the level
# --------------------------------------------------------------------------


def door(hinge_x, z_face):
    """Door leaf in the study doorway (x 1.6..2.7 in the wall at z = -3.2),
    flush with the study face z_face; hinge at its west edge. At +90 deg
    (right-handed about +y) it swings into the study along the jamb, at
    -90 into the corridor: neither pose touches a wall."""
    M.group('door')
    x0 = hinge_x
    box('wood_door', (x0, 0.01, z_face), (x0 + 1.0, 2.11, z_face + 0.05))
    # raised panels on the study face only (a flat corridor face keeps the
    # -90 deg pose clear of the jamb too)
    for zz, dz in ((z_face, -0.012),):
        for y0, y1 in ((0.15, 0.95), (1.1, 1.95)):
            lo = (x0 + 0.15, y0, min(zz, zz + dz))
            hi = (x0 + 0.85, y1, max(zz, zz + dz))
            box('wood_door', lo, hi)
    # knobs on both sides, 0.9 m from the hinge
    for zz, s in ((z_face, -1), (z_face + 0.05, 1)):
        kt = (x0 + 0.9, 1.0, zz)
        cylinder('brass', 0.012, 0.0, 0.045, 12, rot_x(90 * s), kt)
        sphere('brass', 0.03, add(kt, (0, 0, s * 0.06)), 12, 6)


LIGHTS = [
    # hall
    ((-4.2, 2.5, 3.0), (1.0, 0.93, 0.82), 6.0),
    ((0.0, 2.5, 3.0), (1.0, 0.93, 0.82), 6.0),
    ((4.2, 2.5, 3.0), (1.0, 0.93, 0.82), 6.0),
    # mirror corridor
    ((-1.75, 2.5, -2.1), (0.95, 0.95, 1.0), 4.0),
    ((1.75, 2.5, -2.1), (0.95, 0.95, 1.0), 4.0),
    # library
    ((-4.8, 2.5, -6.6), (1.0, 0.86, 0.70), 5.0),
    ((-2.2, 2.5, -6.6), (1.0, 0.86, 0.70), 5.0),
    # study
    ((2.2, 2.5, -6.6), (0.95, 0.97, 1.0), 5.0),
    ((4.8, 2.5, -6.6), (0.95, 0.97, 1.0), 5.0),
]

DOOR_HINGE = (1.66, 0.0, -3.3)


def build():
    build_walls()
    build_floors_ceilings()

    # ---- mirrors ----------------------------------------------------------
    # the facing pair at the two ends of the corridor (planes x = -6.88 and 6.88)
    mirror('corridor_west', 'mirror_clear', (-3.5, 0, -2.1), (1, 0, 0), 1.2, 0.4, 2.4)
    mirror('corridor_east', 'mirror_clear', (3.5, 0, -2.1), (-1, 0, 0), 1.2, 0.4, 2.4)
    # the long one on the hall's east wall (seen grazing by camera "grazing")
    mirror('hall_long', 'mirror_cool', (6.9, 0, 3.0), (-1, 0, 0), 4.8, 0.5, 2.3, 0.07)
    # above the library fireplace, on the chimney breast front (z = -9.5)
    mirror('library_fireplace', 'mirror_warm', (-3.5, 0, -9.5), (0, 0, 1), 1.2, 1.45, 2.55)
    # beside the study doorway, on the study face of the corridor wall
    mirror('study_door', 'mirror_clear', (3.55, 0, -3.3), (0, 0, -1), 0.9, 0.45, 2.25)

    # ---- lamps --------------------------------------------------------------
    rooms_of = ['hall', 'hall', 'hall', 'corridor', 'corridor', 'library', 'library', 'study', 'study']
    count = {}
    for (p, _, _), rn in zip(LIGHTS, rooms_of):
        count[rn] = count.get(rn, 0) + 1
        ceiling_lamp('lamp_%s_%d' % (rn, count[rn]), p[0], p[2])

    # ---- hall ---------------------------------------------------------------
    column('column_hall_nw', -2.6, 1.6)
    column('column_hall_ne', 2.6, 1.6)
    column('column_hall_sw', -2.6, 5.2)
    column('column_hall_se', 2.6, 5.2)
    M.group('rug_hall')
    box('rug', (-5.7, 0.0, 2.2), (-4.1, 0.012, 4.6))
    sofa('sofa_hall', -6.45, 3.4, 90.0)
    table_round('table_hall_coffee', -4.9, 3.4, 0.45, 0.45, 'marble_white', 'frame_wood')
    bench('bench_hall_mirror', 4.6, 3.0, 90.0)
    pedestal('pedestal_hall_centre', 0.0, 3.4)
    M.group('sphere_hall_centre')
    sphere('sculpture_silver', 0.3, (0.0, 1.29, 3.4), 32, 16)
    pedestal('pedestal_hall_west', -4.6, 0.3)
    M.group('torus_hall')
    torus('sculpture_bronze', 0.26, 0.08, (-4.6, 1.0 + 0.26 + 0.08 - 0.005, 0.3), rot_x(90), 36, 14)
    pedestal('pedestal_hall_east', 4.6, 0.5)
    M.group('sphere_hall_east')
    sphere('sculpture_red', 0.22, (4.6, 1.21, 0.5), 24, 12)
    pot_plant('plant_hall_nw', -6.35, -0.35, 1.1, 3)
    pot_plant('plant_hall_ne', 6.35, -0.35, 1.1, 4)
    pot_plant('plant_hall_s1', -1.6, 6.45, 1.0, 5)
    pot_plant('plant_hall_s2', 1.6, 6.45, 1.0, 6)
    sideboard('sideboard_hall', 0.0, 6.67, 180.0)
    vase('vase_hall_1', -0.55, 0.85, 6.67, 'ceramic_blue', 1.0)
    vase('vase_hall_2', 0.5, 0.85, 6.67, 'ceramic_white', 0.8)

    # ---- library ------------------------------------------------------------
    fireplace(-3.5, -9.9)
    bookshelf('bookshelf_library_1', -6.7, -8.5, 90.0, 101)
    bookshelf('bookshelf_library_2', -6.7, -6.3, 90.0, 202)
    armchair('armchair_library_w', -4.6, -7.9, yaw_towards((-4.6, -7.9), (-3.5, -9.5)))
    armchair('armchair_library_e', -2.4, -7.9, yaw_towards((-2.4, -7.9), (-3.5, -9.5)))
    floor_lamp('floorlamp_library', -5.4, -8.9)
    table_round('table_library', -5.2, -4.5, 0.55)
    chair('chair_library_1', -5.95, -4.5, 90.0)
    chair('chair_library_2', -5.2, -5.25, 0.0)
    globe('globe_library', -0.8, -4.0)
    pot_plant('plant_library_ne', -0.65, -9.35, 1.0, 7)

    # ---- study --------------------------------------------------------------
    desk('desk_study', 3.5, -9.45, 0.0)
    chair('chair_study_desk', 3.5, -8.6, 180.0)
    desk_lamp('desklamp_study', 4.1, 0.76, -9.6)
    bookshelf('bookshelf_study', 6.7, -8.1, -90.0, 303)
    table_round('table_study', 1.3, -5.3, 0.5)
    chair('chair_study_1', 0.55, -5.3, 90.0)
    chair('chair_study_2', 1.3, -6.05, 0.0)
    pedestal('pedestal_study', 6.2, -4.0, 0.4, 0.9)
    M.group('sphere_study')
    sphere('sculpture_silver', 0.2, (6.2, 1.09, -4.0), 24, 12)
    pot_plant('plant_study_ne', 6.4, -9.45, 1.0, 8)
    pot_plant('plant_study_nw', 0.6, -9.4, 1.0, 9)

    # ---- corridor (small plants in the corners, mirrored without end) -----
    for k, (x, z) in enumerate(((-3.22, -2.86), (-3.22, -1.34), (3.22, -2.86), (3.22, -1.34))):
        pot_plant('plant_corridor_%d' % (k + 1), x, z, 0.55, 20 + k, 24, 12, 2)

    # ---- the swinging door -------------------------------------------------
    door(DOOR_HINGE[0], DOOR_HINGE[2])


def level_json():
    spawn_eye = (-1.0, 1.7, 6.0)
    spawn_at = (6.88, 1.4, 3.0)
    dx, dz = spawn_at[0] - spawn_eye[0], spawn_at[2] - spawn_eye[2]
    spawn_yaw = math.degrees(math.atan2(-dx, -dz))
    tour = [((-4.5, 1.7, 5.8), (0.0, 1.5, 0.6)),
            ((0.0, 1.7, 0.6), (0.0, 1.6, -3.0)),
            ((0.0, 1.7, -2.1), (3.48, 1.5, -2.0)),
            ((-2.3, 1.7, -2.1), (-2.3, 1.5, -6.0)),
            ((-2.3, 1.7, -5.5), (-3.5, 1.8, -9.5)),
            ((-1.2, 1.7, -7.0), (3.0, 1.5, -7.0)),
            ((2.2, 1.7, -7.0), (2.15, 1.2, -3.4))]
    return {
        'name': 'Gallery',
        'mesh': 'gallery.obj',
        'spawn': {'eye': r4(spawn_eye), 'yaw_deg': round(spawn_yaw, 2), 'pitch_deg': 0},
        'ambient': [0.06, 0.06, 0.06],
        'background': [0, 0, 0],
        'lights': [{'position': r4(p), 'color': r4(c), 'intensity': i} for p, c, i in LIGHTS],
        'cameras': {
            'corridor': cam((-1.0, 1.7, -1.65), (3.48, 1.45, -2.3)),
            'grazing': cam((6.15, 1.7, 6.4), (6.88, 1.4, 3.0)),
            'hall': cam((-1.6, 1.7, -0.4), (6.0, 1.0, 4.6)),
            'door': cam((4.6, 1.7, -7.6), (2.6, 1.1, -3.4)),
            'library': cam((-2.0, 1.7, -4.2), (-3.5, 1.9, -9.5)),
            'tour': {'fov': 60,
                     'path': [{'eye': r4(e), 'at': r4(a)} for e, a in tour],
                     'seconds_per_point': 2},
        },
        'movers': [
            {'object': 'door',
             'rotate': {'pivot': r4(DOOR_HINGE), 'axis': [0, 1, 0],
                        'degrees_per_second': 30, 'range_deg': [0, 90]},
             'mode': 'pingpong'},
        ],
        'render': {'max_depth': 3},
    }


def write_mtl(path):
    write_materials(path, MATERIALS, ['Mirage level "Gallery" -- generated by tools/gen_gallery.py; do not edit.',
                                      'Kd linear; map_Kd textures are sRGB; mirrors: illum 3, reflectivity Ks.'],
                    tex_dir='textures/')


def main(argv):
    out = os.path.join(ROOT, 'levels', 'gallery')
    if len(argv) > 1:
        if len(argv) == 3 and argv[1] == '--out':
            out = argv[2]
        else:
            sys.stderr.write('usage: gen_gallery.py [--out DIR]\n')
            return 2
    os.makedirs(os.path.join(out, 'textures'), exist_ok=True)
    build()
    M.write(os.path.join(out, 'gallery.obj'), 'gallery.mtl')
    write_mtl(os.path.join(out, 'gallery.mtl'))
    with open(os.path.join(out, 'gallery.json'), 'w', newline='\n') as f:
        json.dump(level_json(), f, indent=2)
        f.write('\n')
    used = {m['tex'] for m in MATERIALS.values() if m['tex']}
    for name, fn, size in TEXTURES:
        if name in used:
            write_png(os.path.join(out, 'textures', name + '.png'), size, size, fn(size))
    print('gallery: %d triangles, %d groups, %d materials, %d lights, %d mirrors -> %s'
          % (M.tris, len(M.groups), len(MATERIALS), len(LIGHTS), len(MIRRORS), out))
    for mi in MIRRORS:
        print('  %s: centre %s normal %s %gx%g m (frame %s)'
              % (mi['group'], mi['centre'], mi['normal'], mi['width'], mi['height'], mi['frame']))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
