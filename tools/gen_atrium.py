#!/usr/bin/env python3
"""Generate the level levels/atrium/ (DESIGN section 2): a glass-roofed atrium
and a side gallery, built to exercise glass (a thick pane, a solid sphere, a
water surface) and mirror <-> glass chains.

Writes atrium.json, atrium.obj, atrium.mtl, textures/*.png (procedural,
encoded by tools/levelkit.py) and README.md.

Standard library only; no randomness except a fixed-seed LCG and a fixed
integer hash, so two runs produce byte-identical files.

    python3 tools/gen_atrium.py            # writes levels/atrium/
    python3 tools/gen_atrium.py --out DIR  # writes elsewhere
    python3 tools/check_atrium.py          # checks what it wrote

Conventions: metres, right-handed, y up, floor at y = 0; the atrium's
ceiling (the underside of its roof) at 4.5, the gallery's at 3.0. Every
solid is a closed mesh wound counter-clockwise seen from outside; every
triangle is oriented against an explicit outward direction, so the winding
cannot depend on the order corners were listed in. Vectors, the PNG
writer, noise, the OBJ builder and box/lathe/sphere come from
tools/levelkit.py; the mirrors and furniture follow tools/gen_gallery.py.
"""
import json
import math
import os
import sys
from levelkit import write_mtl as write_materials
from levelkit import (Mesh, Solids, BOX_FACES, FBM, IDENT, LCG, PNoise, add, cam, cross, dot, fmt,
                      ihash, mat_apply, mul, norm, place, r4, rot_y, sub, write_png)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TITLE = 'Atrium'
TOOL = 'tools/gen_atrium.py'

# --------------------------------------------------------------------------
# procedural textures
# --------------------------------------------------------------------------


def hsv(h, s, v):
    h = (h % 1.0) * 6.0
    i = int(h)
    f = h - i
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    return [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i % 6]


def tex_parquet(n=512):
    """(From gen_gallery.) 8 rows of planks, staggered joints. Tile 1.6 m."""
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
            tone = 0.82 + 0.3 * ihash(pid, 3, 5)
            g = grain.at(u + 0.37 * pid, v)
            rings = 0.5 + 0.5 * math.sin(2 * math.pi * (vy * 3.0 + 6.0 * g + pid * 0.31))
            f = 0.93 + 0.14 * fine.at(u, v)
            k = tone * f * (0.82 + 0.22 * rings)
            r, gg, b = 0.62 * k, 0.40 * k, 0.22 * k
            edge_v = min(vy, 1 - vy) * (n / 8)
            edge_u = min((uu * 2) % 1.0, 1 - (uu * 2) % 1.0) * (n / 2)
            if edge_v < 1.0 or edge_u < 1.0:
                r, gg, b = r * 0.45, gg * 0.45, b * 0.45
            line.append((r, gg, b))
        rows.append(line)
    return rows


def tex_plaster(n=256):
    """(From gen_gallery.) Faint cloudy plaster; tinted by Kd."""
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


def tex_wood(n=256):
    """(From gen_gallery.) Furniture wood, grain along u. Tile 1 m."""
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


def tex_floor_tiles(n=512):
    """Atrium floor: 4 x 4 travertine tiles (0.5 m at the 2 m repeat) with
    dark slate diamonds at their corners and thin grout."""
    veins = FBM(2, 8, 4, 101)
    cloud = FBM(8, 8, 3, 102)
    pore = PNoise(128, 128, 103)
    t = n // 4
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            ti, tj = i // t, j // t
            gi, gj = i % t, j % t
            tone = 0.9 + 0.16 * ihash(ti, tj, 104)
            band = 0.5 + 0.5 * math.sin(2 * math.pi * (v * 12 + 3.0 * veins.at(u, v) + ti * 0.37))
            k = tone * (0.86 + 0.08 * band + 0.08 * cloud.at(u, v))
            if pore.at(u, v) < 0.12:
                k *= 0.8
            px = (0.80 * k, 0.72 * k, 0.58 * k)
            # diamonds centred on the tile corners (lattice points)
            du = min(gi, t - gi) / t
            dv = min(gj, t - gj) / t
            if du + dv < 0.16:
                s = 0.9 + 0.2 * cloud.at(u * 3, v * 3)
                px = (0.10 * s, 0.14 * s, 0.13 * s)
                if du + dv > 0.14:
                    px = (0.55, 0.50, 0.42)
            elif gi < 2 or gj < 2:
                px = (0.50, 0.46, 0.40)
            line.append(px)
        rows.append(line)
    return rows


def tex_ashlar(n=512):
    """Sandstone ashlar, 4 courses x 2 blocks per tile row, running bond.
    Tile 1.2 m -> blocks 0.6 x 0.3 m."""
    speck = PNoise(128, 128, 111)
    cloud = FBM(8, 8, 3, 112)
    strata = FBM(2, 16, 3, 113)
    ch = n // 4
    bw = n // 2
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
            bid = (ii // bw) + 2 * course
            bi = ii % bw
            if jj < 3 or bi < 3:
                k = 0.72 + 0.08 * speck.at(u, v)
                px = (k, k * 0.97, k * 0.92)
            else:
                tone = 0.86 + 0.22 * ihash(bid, 9, 114)
                st = 0.93 + 0.1 * strata.at(u + 0.31 * bid, v)
                k = tone * st * (0.9 + 0.14 * cloud.at(u, v)) * (0.93 + 0.1 * speck.at(u, v))
                edge = min(jj - 3, ch - 1 - jj, bi - 3, bw - 1 - bi)
                if edge < 3:
                    k *= 0.88 + 0.04 * edge
                px = (0.80 * k, 0.68 * k, 0.50 * k)
            line.append(px)
        rows.append(line)
    return rows


def tex_mosaic(n=512):
    """Basin bottom: 32 x 32 tesserae per 0.6 m repeat (about 1.9 cm each):
    deep blue field, turquoise and white waves, a gold star at the centre;
    dark grout."""
    t = n // 32
    rows = []
    for j in range(n):
        tj, gj = j // t, j % t
        line = []
        for i in range(n):
            ti, gi = i // t, i % t
            w = (ti + int(round(3.0 * math.sin(2 * math.pi * tj / 16.0)))) % 16
            jit = 0.85 + 0.3 * ihash(ti, tj, 121)
            if w < 2:
                c = (0.86, 0.90, 0.88)
            elif w < 4:
                c = (0.10, 0.62, 0.66)
            else:
                c = hsv(0.60 + 0.04 * ihash(ti, tj, 122), 0.85, 0.55)
            dx, dy = abs(ti - 15.5), abs(tj - 15.5)
            if dx + dy < 7.5 and (dx < 1.0 or dy < 1.0 or abs(dx - dy) < 1.0):
                c = (0.85, 0.65, 0.15)
            if max(dx, dy) < 1.5:
                c = (0.70, 0.12, 0.08)
            c = (c[0] * jit, c[1] * jit, c[2] * jit)
            if gi < 2 or gj < 2:
                c = (0.22, 0.23, 0.24)
            elif gi == t - 1 or gj == t - 1:
                c = (c[0] * 0.8, c[1] * 0.8, c[2] * 0.8)
            line.append(c)
        rows.append(line)
    return rows


def tex_granite(n=256):
    """Basin stone: grey granite with dark and pink grains. Tile 0.8 m."""
    fine = PNoise(128, 128, 131)
    mid = PNoise(48, 48, 132)
    cloud = FBM(4, 4, 3, 133)
    rows = []
    for j in range(n):
        v = j / n
        line = []
        for i in range(n):
            u = i / n
            k = 0.55 + 0.12 * cloud.at(u, v) + 0.12 * (fine.at(u, v) - 0.5)
            px = (k, k * 0.98, k * 0.97)
            m = mid.at(u, v)
            f = fine.at(u + 0.5, v + 0.5)
            if f < 0.18:
                px = (0.12, 0.12, 0.13)
            elif m > 0.78 and f > 0.55:
                px = (0.72, 0.52, 0.48)
            elif f > 0.9:
                px = (0.88, 0.87, 0.85)
            line.append(px)
        rows.append(line)
    return rows


def tex_art_mural(n=512):
    """The mural behind the glass sphere (3.6 x 2.4 m canvas): a 12 x 8
    checker of rainbow hues (square cells on the canvas), a black grid, a
    white ring and a diagonal band -- lines that refraction visibly bends."""
    rows = []
    for j in range(n):
        v = 1.0 - (j + 0.5) / n                  # canvas v: 0 bottom, 1 top
        line = []
        for i in range(n):
            u = (i + 0.5) / n
            cx, cy = int(u * 12), int(v * 8)
            hue = cx / 12.0 + 0.04 * cy
            light = (cx + cy) % 2 == 0
            c = hsv(hue, 0.75 if light else 0.9, 0.92 if light else 0.45)
            # canvas metres
            x, y = u * 3.6, v * 2.4
            r = math.hypot(x - 1.8, y - 1.2)
            if abs(r - 0.85) < 0.06:
                c = (0.95, 0.95, 0.92)
            if abs((x - y * 1.0) - 0.6) < 0.05:
                c = (0.98, 0.85, 0.2)
            fx, fy = (u * 12) % 1.0, (v * 8) % 1.0
            if min(fx, 1 - fx) < 0.03 or min(fy, 1 - fy) < 0.03:
                c = (0.03, 0.03, 0.03)
            line.append(c)
        rows.append(line)
    return rows


def tex_art_land(n=512):
    """A landscape: sky, sun, two mountain ridges, a lake, a meadow."""
    ridge1 = FBM(4, 1, 4, 141)
    ridge2 = FBM(6, 1, 4, 142)
    cloud = FBM(4, 4, 4, 143)
    grass = PNoise(96, 96, 144)
    rows = []
    for j in range(n):
        v = 1.0 - (j + 0.5) / n
        line = []
        for i in range(n):
            u = (i + 0.5) / n
            h1 = 0.55 + 0.25 * ridge1.at(u, 0.3)
            h2 = 0.45 + 0.18 * ridge2.at(u, 0.7)
            if v > h1:
                s = (v - h1) / (1 - h1 + 1e-6)
                c = (0.95 - 0.55 * s, 0.75 - 0.25 * s, 0.55 + 0.35 * s)
                cl = cloud.at(u * 1.5, v)
                if cl > 0.62:
                    a = min(1.0, (cl - 0.62) * 6)
                    c = tuple(c[k] * (1 - a) + 0.96 * a for k in range(3))
                if math.hypot((u - 0.72) * 1.5, v - 0.8) < 0.07:
                    c = (1.0, 0.92, 0.55)
            elif v > h2:
                s = (v - h2) / (h1 - h2 + 1e-6)
                c = (0.35 + 0.2 * s, 0.38 + 0.18 * s, 0.55 + 0.15 * s)
                if v > h1 - 0.04:
                    c = (0.92, 0.93, 0.96)
            elif v > 0.3:
                c = (0.20, 0.32 + 0.2 * (v - 0.3) / 0.15, 0.16)
            elif v > 0.18:
                c = (0.20, 0.38, 0.58)
                if ((u * 40 + v * 300) % 3.0) < 0.4:
                    c = (0.55, 0.7, 0.85)
            else:
                g = grass.at(u, v)
                c = (0.18 + 0.1 * g, 0.42 + 0.2 * g, 0.12)
                if g > 0.85:
                    c = (0.85, 0.2, 0.15)
            line.append(c)
        rows.append(line)
    return rows


def tex_art_rings(n=256):
    """Op-art target: concentric rings of hues on black."""
    rows = []
    for j in range(n):
        v = 1.0 - (j + 0.5) / n
        line = []
        for i in range(n):
            u = (i + 0.5) / n
            r = math.hypot(u - 0.5, v - 0.5)
            k = int(r * 24)
            if r > 0.47:
                c = (0.05, 0.05, 0.06)
            elif k % 2 == 0:
                c = hsv(k / 12.0, 0.85, 0.9)
            else:
                c = (0.06, 0.06, 0.07)
            line.append(c)
        rows.append(line)
    return rows


def tex_art_blocks(n=256):
    """Bauhaus composition: red square, blue disc, yellow triangle, black bars."""
    rows = []
    for j in range(n):
        v = 1.0 - (j + 0.5) / n
        line = []
        for i in range(n):
            u = (i + 0.5) / n
            c = (0.90, 0.86, 0.76)
            if 0.1 < u < 0.45 and 0.5 < v < 0.88:
                c = (0.78, 0.10, 0.08)
            if math.hypot(u - 0.65, v - 0.38) < 0.22:
                c = (0.10, 0.22, 0.62)
            if 0.12 < v < 0.42 and abs(u - 0.27) < (0.42 - v) * 0.6:
                c = (0.95, 0.78, 0.12)
            if abs(v - 0.47) < 0.015 or abs(u - 0.52) < 0.012 or (abs(u - 0.85) < 0.02 and v > 0.5):
                c = (0.04, 0.04, 0.04)
            line.append(c)
        rows.append(line)
    return rows


TEXTURES = [
    ('floor_tiles', tex_floor_tiles, 512),
    ('parquet', tex_parquet, 512),
    ('ashlar', tex_ashlar, 512),
    ('plaster', tex_plaster, 256),
    ('mosaic', tex_mosaic, 512),
    ('granite', tex_granite, 256),
    ('wood', tex_wood, 256),
    ('art_mural', tex_art_mural, 512),
    ('art_land', tex_art_land, 512),
    ('art_rings', tex_art_rings, 256),
    ('art_blocks', tex_art_blocks, 256),
]

# --------------------------------------------------------------------------
# materials: name -> dict(Kd, Ks, Ns, Ke, illum, tex, scale, Ni, Tf)
# --------------------------------------------------------------------------

MATERIALS = {}


def material(name, kd, ks=None, ns=None, tex=None, scale=1.0, ke=None, illum=2, ni=None, tf=None):
    MATERIALS[name] = dict(kd=kd, ks=ks, ns=ns, tex=tex, scale=scale, ke=ke, illum=illum, ni=ni, tf=tf)


# floors, walls, ceilings
material('floor_atrium', (1.0, 1.0, 1.0), (0.15, 0.15, 0.15), 60, 'floor_tiles', 2.0)
material('floor_gallery', (1.0, 1.0, 1.0), (0.06, 0.06, 0.06), 40, 'parquet', 1.6)
material('threshold_stone', (0.42, 0.40, 0.36), (0.05, 0.05, 0.05), 30)
material('wall_ashlar', (1.0, 1.0, 1.0), None, None, 'ashlar', 1.2)
material('wall_gallery', (0.78, 0.84, 0.80), None, None, 'plaster', 1.0)
material('wall_exterior', (0.6, 0.6, 0.6), None, None, 'plaster', 2.0)
material('trim_white', (0.85, 0.84, 0.80), (0.08, 0.08, 0.08), 40)
material('ceiling_plaster', (0.75, 0.75, 0.75), None, None, 'plaster', 1.5)
# the atrium roof: frosted daylight panels between steel beams
material('roof_frosted', (0.80, 0.86, 0.92), None, None, ke=(0.30, 0.33, 0.36))
material('steel_dark', (0.07, 0.075, 0.08), (0.35, 0.35, 0.35), 80)
# basin
material('stone_granite', (1.0, 1.0, 1.0), (0.08, 0.08, 0.08), 40, 'granite', 0.8)
material('stone_coping', (0.78, 0.76, 0.72), (0.1, 0.1, 0.1), 40, 'granite', 0.8)
material('mosaic', (1.0, 1.0, 1.0), (0.2, 0.2, 0.2), 80, 'mosaic', 0.6)
material('pebble_red', (0.55, 0.12, 0.08), (0.3, 0.3, 0.3), 60)
material('pebble_white', (0.85, 0.84, 0.80), (0.3, 0.3, 0.3), 60)
material('pebble_black', (0.05, 0.05, 0.06), (0.3, 0.3, 0.3), 60)
material('pebble_green', (0.12, 0.40, 0.20), (0.3, 0.3, 0.3), 60)
material('coin_gold', (0.60, 0.45, 0.12), (0.7, 0.6, 0.3), 120)
material('coin_copper', (0.55, 0.25, 0.12), (0.6, 0.4, 0.3), 100)
# wood, fabric, stone furniture
material('wood_dark', (0.45, 0.40, 0.38), (0.1, 0.1, 0.1), 50, 'wood', 1.0)
material('frame_wood', (0.10, 0.06, 0.035), (0.12, 0.12, 0.12), 60)
material('frame_gilt', (0.50, 0.36, 0.12), (0.5, 0.4, 0.2), 70)
material('canvas_edge', (0.80, 0.78, 0.72), None, None)
material('leather_brown', (0.25, 0.12, 0.05), (0.15, 0.15, 0.15), 30)
material('marble_white', (0.82, 0.80, 0.76), (0.2, 0.2, 0.2), 60)
material('marble_grey', (0.45, 0.45, 0.47), (0.2, 0.2, 0.2), 60)
material('terracotta_pot', (0.55, 0.25, 0.12), (0.05, 0.05, 0.05), 20)
material('soil', (0.10, 0.07, 0.04), None, None)
material('bark', (0.20, 0.12, 0.06), None, None)
material('leaf_green', (0.10, 0.32, 0.07), (0.05, 0.05, 0.05), 20)
material('leaf_dark', (0.05, 0.20, 0.05), (0.05, 0.05, 0.05), 20)
material('ceramic_blue', (0.08, 0.16, 0.45), (0.5, 0.5, 0.5), 100)
material('lamp_glow', (0.9, 0.9, 0.88), None, None, ke=(1.0, 0.95, 0.85))
material('brass', (0.45, 0.32, 0.10), (0.6, 0.5, 0.3), 80)
for _i, _c in enumerate([(0.40, 0.06, 0.05), (0.06, 0.14, 0.35), (0.08, 0.28, 0.10),
                         (0.45, 0.33, 0.10), (0.22, 0.10, 0.20), (0.55, 0.50, 0.40)]):
    material('book_%d' % (_i + 1), _c, None, None)
# paintings (the canvas front carries the whole picture once)
material('art_mural', (1.0, 1.0, 1.0), None, None, 'art_mural')
material('art_land', (1.0, 1.0, 1.0), None, None, 'art_land')
material('art_rings', (1.0, 1.0, 1.0), None, None, 'art_rings')
material('art_blocks', (1.0, 1.0, 1.0), None, None, 'art_blocks')
# mirrors: illum 3, reflectivity Ks
material('mirror_atrium', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
material('mirror_gallery', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
material('mirror_convex', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)
# glass: illum 7, Ni, Tf; Kd is what --method flat shows
material('glass_wall', (0.7, 0.8, 0.8), None, None, illum=7, ni=1.5, tf=(0.95, 0.98, 0.97))
material('glass_sphere', (0.7, 0.8, 0.8), None, None, illum=7, ni=1.5, tf=(1.0, 1.0, 1.0))
material('water', (0.55, 0.72, 0.78), None, None, illum=7, ni=1.33, tf=(0.8, 0.92, 0.95))

# --------------------------------------------------------------------------
# OBJ builder (from gen_gallery)
# --------------------------------------------------------------------------


M = Mesh(TITLE, TOOL, MATERIALS)
SOLIDS = Solids(M)
# The solids of this level's mesh, under the names the builders use.
box, grid_slab, lathe, cylinder, sphere = (
    SOLIDS.box,
    SOLIDS.grid_slab,
    SOLIDS.lathe,
    SOLIDS.cylinder,
    SOLIDS.sphere)


def prism(mat, poly, y0, y1, centre):
    """Vertical prism over a polygon [(x, z)] (listed in either sense) that
    is star-shaped seen from `centre` (x, z): the caps are fanned from it."""
    cx, cz = centre
    n = len(poly)
    for k in range(n):
        (ax, az), (bx, bz) = poly[k], poly[(k + 1) % n]
        M.tri(mat, ((cx, y1, cz), (ax, y1, az), (bx, y1, bz)), (0, 1, 0))
        M.tri(mat, ((cx, y0, cz), (ax, y0, az), (bx, y0, bz)), (0, -1, 0))
        mx, mz = 0.5 * (ax + bx) - cx, 0.5 * (az + bz) - cz
        ex, ez = bx - ax, bz - az
        out = (ez, 0.0, -ex)
        if out[0] * mx + out[2] * mz < 0:
            out = (-ez, 0.0, ex)
        M.quad(mat, [(ax, y0, az), (bx, y0, bz), (bx, y1, bz), (ax, y1, az)], out)


# --------------------------------------------------------------------------
# floor plan
# --------------------------------------------------------------------------

T = 0.2                       # wall thickness
H_ATRIUM = 4.5                # underside of the atrium roof
H_GALLERY = 3.0
BEAM_Y = 4.3                  # underside of the roof beams

ROOMS = {                     # interior rectangles (x0, x1, z0, z1), between wall faces
    'atrium': (-6.0, 6.0, -5.0, 5.0),
    'gallery': (6.2, 10.2, -5.0, 5.0),
}
ROOM_H = {'atrium': H_ATRIUM, 'gallery': H_GALLERY}
FLOOR_MAT = {'atrium': 'floor_atrium', 'gallery': 'floor_gallery'}
WALL_MAT = {'atrium': 'wall_ashlar', 'gallery': 'wall_gallery'}
BUILDING = (-6.2, 10.4, -5.2, 5.2)

# the partition x = 6.0 .. 6.2 between the atrium (west) and the gallery
PART_X0, PART_X1 = 6.0, 6.2
DOOR_Z = (2.4, 3.6)           # doorway, 1.2 m wide
DOOR_TOP = 2.3
WIN_Z = (-3.6, -0.4)          # opening for the glass wall (frame + pane)
WIN_Y = (0.25, 2.85)
# the glass pane: 3.0 x 2.4 x 0.1 m, 1 mm clear of its frame all round
GLASS_LO = (6.05, 0.35, -3.5)
GLASS_HI = (6.15, 2.75, -0.5)

# the basin (outer 2.9 x 1.9 m, walls 0.2 m, inner opening 2.5 x 1.5 m)
BASIN_C = (0.0, 1.5)
BASIN_IN = (1.25, 0.75)       # inner half sizes (x, z)
BASIN_WALL = 0.2
BASIN_TOP = 0.60              # top of the walls; the coping sits on them
RIM = 0.65                    # top of the coping
BASIN_FLOOR = 0.15            # top of the mosaic bottom: inner depth 0.5 m
WATER_Y = 0.61                # 4 cm below the rim

# the glass sphere on its pedestal
SPHERE_C_XZ = (-3.0, -2.8)
SPHERE_R = 0.45
PED_H = 0.9
SPHERE_GAP = 0.001
SPHERE_C = (SPHERE_C_XZ[0], PED_H + SPHERE_GAP + SPHERE_R, SPHERE_C_XZ[1])
SPHERE_SEG, SPHERE_RINGS = 64, 32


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


def wall_box(lo, hi):
    box(wall_face_mat, lo, hi)


def build_walls():
    ya, yg = H_ATRIUM + 0.1, H_GALLERY + 0.1
    for name, z0, z1 in (('wall_north', -5.2, -5.0), ('wall_south', 5.0, 5.2)):
        M.group(name + '_atrium')
        wall_box((-6.2, -0.1, z0), (6.2, ya, z1))
        M.group(name + '_gallery')
        wall_box((6.2, -0.1, z0), (10.4, yg, z1))
    M.group('wall_west')
    wall_box((-6.2, -0.1, -5.01), (-6.0, ya, 5.01))
    M.group('wall_east')
    wall_box((10.2, -0.1, -5.01), (10.4, yg, 5.01))
    # the partition: full-height pieces, the sill and the head of the glass
    # wall's opening, the doorway's lintel
    M.group('wall_partition')
    x0, x1 = PART_X0, PART_X1
    wall_box((x0, -0.1, -5.01), (x1, ya, WIN_Z[0]))
    wall_box((x0, -0.1, WIN_Z[0]), (x1, WIN_Y[0], WIN_Z[1]))
    wall_box((x0, WIN_Y[1], WIN_Z[0]), (x1, ya, WIN_Z[1]))
    wall_box((x0, -0.1, WIN_Z[1]), (x1, ya, DOOR_Z[0]))
    wall_box((x0, DOOR_TOP, DOOR_Z[0]), (x1, ya, DOOR_Z[1]))
    wall_box((x0, -0.1, DOOR_Z[1]), (x1, ya, 5.01))
    M.group('threshold_gallery')
    grid_slab('threshold_stone', [x0, x1], list(DOOR_Z), -0.1, 0.0)


def build_floors_ceilings():
    M.group('floor_atrium')
    grid_slab('floor_atrium', [-6.0, 6.0], [-5.0, DOOR_Z[0], DOOR_Z[1], 5.0], -0.1, 0.0)
    M.group('floor_gallery')
    grid_slab('floor_gallery', [6.2, 10.2], [-5.0, DOOR_Z[0], DOOR_Z[1], 5.0], -0.1, 0.0)
    M.group('ceiling_gallery')
    box('ceiling_plaster', (6.2, H_GALLERY, -5.0), (10.2, H_GALLERY + 0.1, 5.0))
    # the atrium roof: frosted panels (glowing in lit shading), steel beams
    M.group('ceiling_atrium')
    box('roof_frosted', (-6.0, H_ATRIUM, -5.0), (6.0, H_ATRIUM + 0.1, 5.0))
    M.group('beam_roof')
    for x in BEAMS_X:
        box('steel_dark', (x - 0.06, BEAM_Y, -5.0), (x + 0.06, H_ATRIUM, 5.0))
    for z in BEAMS_Z:          # cross beams, split so they do not overlap the long ones
        cuts = [-6.0] + [c for x in BEAMS_X for c in (x - 0.06, x + 0.06)] + [6.0]
        for a, b in zip(cuts[0::2], cuts[1::2]):
            box('steel_dark', (a, BEAM_Y + 0.04, z - 0.05), (b, H_ATRIUM, z + 0.05))


BEAMS_X = (-4.2, -1.4, 1.4, 4.2)
BEAMS_Z = (-2.5, 0.5, 3.5)

# --------------------------------------------------------------------------
# mirrors
# --------------------------------------------------------------------------

MIRRORS = []       # for the report / README


def mirror(name, mat, wall_point, n, width, y0, y1, frame=0.06):
    """(From gen_gallery.) A planar mirror hung 2 cm in front of the wall
    face through wall_point with inward normal n (horizontal), centred on
    wall_point horizontally, spanning y0..y1. Its frame (group
    frame_<name>) is four boxes from 1 cm inside the wall to 1 cm proud of
    the glass, overlapping the glass edge by 1 cm, so the gap behind the
    glass is sealed."""
    n = norm(n)
    r = (n[2], 0.0, -n[0])
    rows = ((r[0], 0.0, n[0]), (r[1], 1.0, n[1]), (r[2], 0.0, n[2]))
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
    MIRRORS.append(dict(group='mirror_' + name, frame='frame_' + name, material=mat, kind='planar',
                        centre=[round(c, 4) for c in add(t, add(mul(n, 0.02), (0, (y0 + y1) / 2, 0)))],
                        normal=[round(c, 4) for c in n], width=width, height=round(y1 - y0, 4),
                        bottom=y0))


def convex_mirror(name, mat, xc, z_wall, R, half_deg, y0, y1, seg=24):
    """A convex cylinder-section mirror on a wall whose room face is the
    plane z = z_wall with the room at -z (vertical axis behind the wall).
    Its two vertical edges stand 2 cm off the wall; smooth analytic vn point
    into the room. The frame seals the gap behind it: two caps (prisms over
    the section's footprint, from 1 cm inside the wall to 1 cm proud of the
    glass, overlapping the glass edge by 1 cm) and two side battens."""
    a = math.radians(half_deg)
    z_edge = z_wall - 0.02
    za = z_edge + R * math.cos(a)             # the axis, behind the wall

    def P(ang, y):
        return (xc + R * math.sin(ang), y, za - R * math.cos(ang))

    def N(ang):
        return (math.sin(ang), 0.0, -math.cos(ang))

    M.group('mirror_' + name)
    for s in range(seg):
        a0 = -a + 2 * a * s / seg
        a1 = -a + 2 * a * (s + 1) / seg
        am = 0.5 * (a0 + a1)
        M.quad(mat, (P(a0, y0), P(a1, y0), P(a1, y1), P(a0, y1)), N(am), None,
               (N(a0), N(a1), N(a1), N(a0)))
    M.group('frame_' + name)
    Rc = R + 0.01
    ae = math.acos((za - z_edge) / Rc)        # where the proud arc meets the edge line
    ex = Rc * math.sin(ae)
    poly = [(xc + Rc * math.sin(-ae + 2 * ae * k / seg), za - Rc * math.cos(-ae + 2 * ae * k / seg))
            for k in range(seg + 1)]
    poly += [(xc + ex + 0.05, z_edge), (xc + ex + 0.05, z_wall + 0.01),
             (xc - ex - 0.05, z_wall + 0.01), (xc - ex - 0.05, z_edge)]
    fan = (xc, 0.5 * (z_edge + z_wall + 0.01))   # behind the glass: sees every edge
    prism('frame_gilt', poly, y0 - 0.05, y0 + 0.01, fan)
    prism('frame_gilt', poly, y1 - 0.01, y1 + 0.05, fan)
    xe = R * math.sin(a)
    for s in (-1, 1):
        lo_x = min(xc + s * (xe - 0.012), xc + s * (xe + 0.05))
        hi_x = max(xc + s * (xe - 0.012), xc + s * (xe + 0.05))
        box('frame_gilt', (lo_x, y0 + 0.01, z_edge - 0.02), (hi_x, y1 - 0.01, z_wall + 0.01))
    apex = za - R
    MIRRORS.append(dict(group='mirror_' + name, frame='frame_' + name, material=mat, kind='convex',
                        centre=[round(xc, 4), round((y0 + y1) / 2, 4), round(apex, 4)],
                        normal=[0.0, 0.0, -1.0], width=round(2 * xe, 4), height=round(y1 - y0, 4),
                        bottom=y0, radius=R, half_deg=half_deg, axis=[round(xc, 4), round(za, 4)]))


# --------------------------------------------------------------------------
# furniture (each piece its own group)
# --------------------------------------------------------------------------


def bench(name, x, z, yaw, length=1.6):
    """(From gen_gallery.) Upholstered top on two wooden end frames."""
    m, t = place(x, z, yaw)
    M.group(name)
    hl = length / 2
    box('leather_brown', (-hl, 0.38, -0.22), (hl, 0.46, 0.22), m, t)
    for sx in (-1, 1):
        cx = sx * (hl - 0.12)
        box('wood_dark', (cx - 0.03, 0.0, -0.2), (cx + 0.03, 0.38, 0.2), m, t)
    box('wood_dark', (-hl + 0.15, 0.12, -0.02), (hl - 0.15, 0.18, 0.02), m, t)


def stone_bench(name, x, z, yaw, length=1.8):
    """A granite slab on two blocks."""
    m, t = place(x, z, yaw)
    M.group(name)
    hl = length / 2
    box('stone_coping', (-hl, 0.36, -0.24), (hl, 0.45, 0.24), m, t)
    for sx in (-1, 1):
        cx = sx * (hl - 0.25)
        box('stone_granite', (cx - 0.12, 0.0, -0.2), (cx + 0.12, 0.36, 0.2), m, t)


def bookshelf(name, x, z, yaw, seed, width=1.8, height=2.2, depth=0.38):
    """(From gen_gallery.) Front local +z, back against a wall."""
    m, t = place(x, z, yaw)
    M.group(name)
    hw, hd = width / 2, depth / 2
    th = 0.025
    wd = 'wood_dark'
    box(wd, (-hw, 0.0, -hd - 0.01), (-hw + th, height, hd), m, t)
    box(wd, (hw - th, 0.0, -hd - 0.01), (hw, height, hd), m, t)
    box(wd, (-hw + th, height - th, -hd - 0.01), (hw - th, height, hd), m, t)
    box(wd, (-hw + th, 0.0, -hd - 0.01), (hw - th, 0.08, hd), m, t)
    box(wd, (-hw + th, 0.08, -hd - 0.01), (hw - th, height - th, -hd + 0.01), m, t)
    nshelf = 5
    gap = (height - th - 0.08) / nshelf
    rng = LCG(seed)
    for s in range(nshelf):
        yb = 0.08 + s * gap
        if s > 0:
            box(wd, (-hw + th, yb - th, -hd + 0.01), (hw - th, yb, hd), m, t)
        xcur = -hw + th + 0.02
        while True:
            bw = rng.uniform(0.04, 0.08)
            if xcur + bw > hw - th - 0.02:
                break
            if rng.next() < 0.08:
                xcur += rng.uniform(0.06, 0.16)
                continue
            bh = min(gap - th - 0.03, rng.uniform(0.18, 0.30))
            bd = rng.uniform(0.20, 0.28)
            mat = 'book_%d' % (1 + int(rng.next() * 6) % 6)
            box(mat, (xcur, yb, -hd + 0.02), (xcur + bw, yb + bh, -hd + 0.02 + bd), m, t)
            xcur += bw + 0.002


def column(name, x, z, top):
    """Classical column from the floor to `top`: square plinth and abacus
    (boxes), turned base, entasis shaft and capital (lathe)."""
    M.group(name)
    t = (x, 0.0, z)
    box('marble_white', (x - 0.3, 0.0, z - 0.3), (x + 0.3, 0.12, z + 0.3))
    ys0, ys1 = 0.28, top - 0.52
    prof = [(0, 0.12), (0.27, 0.12), (0.27, 0.16), (0.25, 0.19), (0.25, 0.21), (0.23, 0.24),
            (0.215, 0.26), (0.215, 0.28)]
    ys = [ys0 + (ys1 - ys0) * k / 8 for k in range(9)]
    for yk in ys[1:]:
        u = (yk - ys0) / (ys1 - ys0)
        prof.append((0.215 - 0.035 * u * u, yk))
    c0 = ys1
    prof += [(0.2, c0 + 0.03), (0.22, c0 + 0.06), (0.22, c0 + 0.08), (0.25, c0 + 0.16),
             (0.29, c0 + 0.26), (0.29, c0 + 0.30), (0, c0 + 0.30)]
    lathe('marble_white', prof, 32, IDENT, t)
    box('marble_white', (x - 0.32, c0 + 0.30, z - 0.32), (x + 0.32, top, z + 0.32))


def pedestal(name, x, z, w=0.45, h=1.0, mat='marble_grey'):
    """(From gen_gallery.) Foot, shaft and top slab; the top is at y = h."""
    M.group(name)
    box(mat, (x - w / 2 - 0.04, 0.0, z - w / 2 - 0.04), (x + w / 2 + 0.04, 0.08, z + w / 2 + 0.04))
    box(mat, (x - w / 2, 0.08, z - w / 2), (x + w / 2, h - 0.05, z + w / 2))
    box(mat, (x - w / 2 - 0.03, h - 0.05, z - w / 2 - 0.03), (x + w / 2 + 0.03, h, z + w / 2 + 0.03))


def pot_plant(name, x, z, scale=1.0, seed=1, seg=24, leaf_seg=14, leaves=3):
    """(From gen_gallery.) Terracotta pot with soil, a trunk and foliage."""
    M.group(name)
    s = scale
    t = (x, 0.0, z)
    lathe('terracotta_pot', [(0, 0), (0.16 * s, 0), (0.18 * s, 0.02 * s), (0.24 * s, 0.38 * s),
                             (0.27 * s, 0.40 * s), (0.27 * s, 0.45 * s), (0.24 * s, 0.45 * s),
                             (0.22 * s, 0.40 * s)], seg, IDENT, t)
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
    """(From gen_gallery.)"""
    M.group(name)
    prof = [(0, 0), (0.06 * s, 0), (0.09 * s, 0.04 * s), (0.11 * s, 0.12 * s), (0.10 * s, 0.20 * s),
            (0.06 * s, 0.27 * s), (0.045 * s, 0.32 * s), (0.055 * s, 0.36 * s), (0.045 * s, 0.36 * s),
            (0.035 * s, 0.33 * s), (0, 0.33 * s)]
    lathe(mat, prof, 24, IDENT, (x, y, z))


def ceiling_lamp(name, x, z, y_ceiling):
    """(From gen_gallery.) A glowing rose on the ceiling above its light."""
    M.group(name)
    yc = y_ceiling
    lathe('lamp_glow', [(0, yc - 0.1), (0.16, yc - 0.1), (0.19, yc - 0.06), (0.19, yc + 0.02),
                        (0, yc + 0.02)], 24, IDENT, (x, 0.0, z))


def pendant_lamp(name, x, z, y_light):
    """A glowing dish 5 cm above its point light, hung from the roof on a
    brass rod (the dish is above the light, so it shades only the roof)."""
    M.group(name)
    y0 = y_light + 0.05
    lathe('lamp_glow', [(0, y0), (0.22, y0), (0.22, y0 + 0.02), (0.08, y0 + 0.14), (0, y0 + 0.14)],
          32, IDENT, (x, 0.0, z))
    cylinder('brass', 0.012, y0 + 0.13, H_ATRIUM + 0.01, 12, IDENT, (x, 0.0, z))


def painting(name, art, wall_point, n, width, y0, y1, frame_mat='frame_gilt', fw=0.07):
    """A canvas (the picture once across its front, v up) on a wall through
    wall_point with inward normal n, from 1 cm inside the wall to 2.5 cm
    proud, in a frame of four boxes that overlaps its edge by 1 cm."""
    n = norm(n)
    r = (n[2], 0.0, -n[0])
    rows = ((r[0], 0.0, n[0]), (r[1], 1.0, n[1]), (r[2], 0.0, n[2]))
    t = (wall_point[0], 0.0, wall_point[2])
    hw = width / 2
    M.group('painting_' + name)
    d0, d1 = -0.01, 0.025
    lo, hi = (-hw, y0, d0), (hw, y1, d1)
    for fn, corners in BOX_FACES:
        pts = [add(mat_apply(rows, tuple(hi[k] if c[k] else lo[k] for k in range(3))), t)
               for c in corners]
        wn = mat_apply(rows, fn)
        if fn == (0, 0, 1):
            uvs = [((c[0] * 1.0), (c[1] * 1.0)) for c in corners]
            M.quad(art, pts, wn, uvs)
        else:
            M.quad('canvas_edge', pts, wn)
    ov = 0.01
    f0, f1 = -0.01, 0.045
    box(frame_mat, (-hw - fw, y0 - fw, f0), (hw + fw, y0 + ov, f1), rows, t)
    box(frame_mat, (-hw - fw, y1 - ov, f0), (hw + fw, y1 + fw, f1), rows, t)
    box(frame_mat, (-hw - fw, y0 + ov, f0), (-hw + ov, y1 - ov, f1), rows, t)
    box(frame_mat, (hw - ov, y0 + ov, f0), (hw + fw, y1 - ov, f1), rows, t)
    PAINTINGS.append(dict(group='painting_' + name, art=art, centre=[round(c, 4) for c in
                          add(t, add(mul(n, d1), (0, (y0 + y1) / 2, 0)))],
                          normal=[round(c, 4) for c in n], width=width, height=round(y1 - y0, 4)))


PAINTINGS = []

# --------------------------------------------------------------------------
# the glass
# --------------------------------------------------------------------------


def glass_wall():
    """The pane (its own group and material, a closed box with flat faces)
    and its steel frame in the partition's opening: four jambs filling the
    opening up to 1 mm short of the pane's edges, and stops on both faces
    that overlap the pane by 2 cm, 1 mm clear of its faces."""
    M.group('glass_wall')
    box('glass_wall', GLASS_LO, GLASS_HI)
    M.group('frame_glass_wall')
    g = 0.001
    o = 0.02
    gx0, gy0, gz0 = GLASS_LO
    gx1, gy1, gz1 = GLASS_HI
    wz0, wz1 = WIN_Z
    wy0, wy1 = WIN_Y
    xa, xb = PART_X0 - 0.01, PART_X1 + 0.01         # jambs 1 cm proud of both wall faces
    sm = 'steel_dark'
    # jambs
    box(sm, (xa, wy0, wz0), (xb, gy0 - g, wz1))
    box(sm, (xa, gy1 + g, wz0), (xb, wy1, wz1))
    box(sm, (xa, gy0 - g, wz0), (xb, gy1 + g, gz0 - g))
    box(sm, (xa, gy0 - g, gz1 + g), (xb, gy1 + g, wz1))
    # stops on both faces
    for s0, s1 in ((xa, gx0 - g), (gx1 + g, xb)):
        box(sm, (s0, gy0 - g, gz0 - g), (s1, gy0 + o, gz1 + g))
        box(sm, (s0, gy1 - o, gz0 - g), (s1, gy1 + g, gz1 + g))
        box(sm, (s0, gy0 + o, gz0 - g), (s1, gy1 - o, gz0 + o))
        box(sm, (s0, gy0 + o, gz1 - o), (s1, gy1 - o, gz1 + g))


def glass_sphere():
    pedestal('pedestal_sphere', SPHERE_C_XZ[0], SPHERE_C_XZ[1], 0.45, PED_H, 'marble_white')
    M.group('glass_sphere')
    sphere('glass_sphere', SPHERE_R, SPHERE_C, SPHERE_SEG, SPHERE_RINGS)


def basin():
    cx, cz = BASIN_C
    ix, iz = BASIN_IN
    w = BASIN_WALL
    x0, x1, z0, z1 = cx - ix, cx + ix, cz - iz, cz + iz
    M.group('basin')
    # long walls (full length), short walls between them: touching, not overlapping
    box('stone_granite', (x0 - w, 0.0, z0 - w), (x1 + w, BASIN_TOP, z0))
    box('stone_granite', (x0 - w, 0.0, z1), (x1 + w, BASIN_TOP, z1 + w))
    box('stone_granite', (x0 - w, 0.0, z0), (x0, BASIN_TOP, z1))
    box('stone_granite', (x1, 0.0, z0), (x1 + w, BASIN_TOP, z1))
    # coping: flush with the inner faces, 3 cm over the outer ones
    c = 0.03
    box('stone_coping', (x0 - w - c, BASIN_TOP, z0 - w - c), (x1 + w + c, RIM, z0))
    box('stone_coping', (x0 - w - c, BASIN_TOP, z1), (x1 + w + c, RIM, z1 + w + c))
    box('stone_coping', (x0 - w - c, BASIN_TOP, z0), (x0, RIM, z1))
    box('stone_coping', (x1, BASIN_TOP, z0), (x1 + w + c, RIM, z1))
    M.group('basin_floor')
    box('mosaic', (x0, 0.0, z0), (x1, BASIN_FLOOR, z1))
    # the water: one horizontal surface over exactly the inner opening,
    # 8 x 5 quads, wound so that its geometric normal points up (into the air)
    M.group('water')
    nx, nz = 8, 5
    for i in range(nx):
        for j in range(nz):
            a = x0 + (x1 - x0) * i / nx
            b = x0 + (x1 - x0) * (i + 1) / nx
            cc = z0 + (z1 - z0) * j / nz
            d = z0 + (z1 - z0) * (j + 1) / nz
            M.quad('water', [(a, WATER_Y, cc), (b, WATER_Y, cc), (b, WATER_Y, d), (a, WATER_Y, d)],
                   (0, 1, 0))
    # pebbles (low half-ellipsoids), coins (flat discs), tiles on the bottom
    M.group('basin_stones')
    y = BASIN_FLOOR
    rng = LCG(404)
    mats = ['pebble_red', 'pebble_white', 'pebble_black', 'pebble_green']
    spots = [(-0.85, -0.35), (-0.55, 0.25), (-0.2, -0.15), (0.15, 0.35), (0.45, -0.3),
             (0.8, 0.15), (1.0, -0.45), (-1.0, 0.45), (0.05, 0.05)]
    for k, (dx, dz) in enumerate(spots):
        a = rng.uniform(0.04, 0.075)
        b = rng.uniform(0.025, 0.045)
        prof = [(0, 0), (a, 0)]
        for q in range(1, 7):
            th = math.pi / 2 * q / 6
            prof.append((a * math.cos(th) if q < 6 else 0.0, b * math.sin(th)))
        lathe(mats[k % 4], prof, 16, rot_y(rng.uniform(0, 90)), (cx + dx, y, cz + dz))
    for k, (dx, dz) in enumerate([(-0.35, -0.45), (0.3, 0.0), (0.65, 0.5), (-0.7, -0.05),
                                  (0.95, 0.45), (-0.05, 0.55)]):
        cylinder('coin_gold' if k % 2 == 0 else 'coin_copper', 0.035 if k % 2 == 0 else 0.028,
                 y, y + 0.006, 20, IDENT, (cx + dx, 0.0, cz + dz))
    # a few loose coloured blocks, turned
    for k, (dx, dz, yaw) in enumerate([(-0.5, -0.6, 20.0), (0.55, 0.6, -35.0), (1.05, -0.05, 60.0)]):
        m, t = place(cx + dx, cz + dz, yaw, y)
        box(mats[(k + 1) % 4], (-0.06, 0.0, -0.04), (0.06, 0.05, 0.04), m, t)


# --------------------------------------------------------------------------
# the level
# --------------------------------------------------------------------------

LIGHTS = [
    # atrium, under the roof
    ((-2.8, 3.7, -2.0), (1.0, 0.96, 0.9), 8.0),
    ((2.8, 3.7, -2.0), (1.0, 0.96, 0.9), 8.0),
    ((-2.8, 3.7, 2.0), (1.0, 0.96, 0.9), 8.0),
    ((2.8, 3.7, 2.0), (1.0, 0.96, 0.9), 8.0),
    # gallery
    ((8.2, 2.6, -2.5), (0.95, 0.95, 1.0), 5.0),
    ((8.2, 2.6, 2.5), (0.95, 0.95, 1.0), 5.0),
]

MIRROR_WEST = dict(point=(-6.0, 0, -2.0), n=(1, 0, 0), width=1.6, y0=0.5, y1=2.4)
MIRROR_EAST = dict(point=(10.2, 0, -2.5), n=(-1, 0, 0), width=1.8, y0=0.5, y1=2.3)
CONVEX = dict(xc=2.4, z_wall=5.0, R=0.9, half_deg=28.0, y0=1.3, y1=2.3)


def build():
    build_walls()
    build_floors_ceilings()

    # ---- glass -----------------------------------------------------------
    glass_wall()
    glass_sphere()
    basin()

    # ---- mirrors ---------------------------------------------------------
    mw, me = MIRROR_WEST, MIRROR_EAST
    mirror('atrium_west', 'mirror_atrium', mw['point'], mw['n'], mw['width'], mw['y0'], mw['y1'])
    mirror('gallery_east', 'mirror_gallery', me['point'], me['n'], me['width'], me['y0'], me['y1'])
    cv = CONVEX
    convex_mirror('convex', 'mirror_convex', cv['xc'], cv['z_wall'], cv['R'], cv['half_deg'],
                  cv['y0'], cv['y1'])

    # ---- lamps -----------------------------------------------------------
    for k, (p, _, _) in enumerate(LIGHTS):
        if p[0] < 6.0:
            pendant_lamp('lamp_atrium_%d' % (k + 1), p[0], p[2], p[1])
        else:
            ceiling_lamp('lamp_gallery_%d' % (k - 3), p[0], p[2], H_GALLERY)

    # ---- atrium ----------------------------------------------------------
    painting('mural', 'art_mural', (-3.0, 0, -5.0), (0, 0, 1), 3.6, 0.5, 2.9)
    painting('atrium_south', 'art_land', (-2.6, 0, 5.0), (0, 0, -1), 2.0, 1.1, 2.4)
    for k, (x, z) in enumerate(((-4.2, 0.5), (4.2, 0.5), (-4.2, 3.5), (4.2, 3.5))):
        column('column_%d' % (k + 1), x, z, BEAM_Y)
    stone_bench('bench_basin_west', -2.55, 1.5, 90.0, 1.4)
    stone_bench('bench_basin_east', 2.55, 1.5, 90.0, 1.4)
    bench('bench_glass', 3.3, -2.0, 90.0)
    pot_plant('plant_atrium_nw', -5.45, -4.45, 1.2, 3)
    pot_plant('plant_atrium_ne', 5.45, -4.45, 1.2, 4)
    pot_plant('plant_atrium_sw', -5.45, 4.45, 1.2, 5)
    pot_plant('plant_atrium_se', 5.45, 4.45, 1.2, 6)

    # ---- gallery (behind the glass wall) ----------------------------------
    painting('gallery_east', 'art_rings', (10.2, 0, 0.8), (-1, 0, 0), 1.4, 1.0, 2.4)
    painting('gallery_north', 'art_land', (8.2, 0, -5.0), (0, 0, 1), 2.0, 1.0, 2.3)
    painting('gallery_south', 'art_blocks', (8.2, 0, 5.0), (0, 0, -1), 1.5, 1.0, 2.5)
    painting('gallery_partition', 'art_blocks', (6.2, 0, 1.0), (1, 0, 0), 1.2, 1.0, 2.2)
    bookshelf('bookshelf_gallery', 10.0, 3.3, -90.0, 505)
    bench('bench_gallery', 8.4, 1.0, 0.0)
    pedestal('pedestal_gallery', 6.95, -4.4, 0.4, 0.9)
    vase('vase_gallery', 6.95, 0.9, -4.4, 'ceramic_blue', 1.3)
    pot_plant('plant_gallery_ne', 9.6, -4.45, 1.0, 7)
    pot_plant('plant_gallery_se', 9.6, 4.55, 1.0, 8)


SPAWN = ((-3.35, 1.7, 4.3), (0.0, 1.0, 1.5))
CAMERAS = {
    'glass_wall': ((3.95, 1.7, -1.22), (6.1, 1.55, -2.0)),
    'glass_grazing': ((5.55, 1.7, 0.35), (6.05, 1.55, -2.0)),
    'sphere': ((-2.75, 1.7, -1.5), SPHERE_C),
    'water': ((0.0, 1.7, 2.85), (0.0, 0.45, 1.55)),
    'water_grazing': ((0.0, 1.15, 3.9), (0.0, 0.61, 1.4)),
    'mirror_glass': ((-3.5, 1.7, -1.34), (-5.98, 1.5, -2.0)),
    'gallery_mirror': ((7.1, 1.7, -1.9), (10.18, 1.4, -2.6)),
    'atrium': ((-2.5, 3.2, 4.4), (2.0, 0.6, -1.8)),
}
TOUR = [(SPAWN[0], SPAWN[1]),
        ((-3.35, 1.7, -1.0), SPHERE_C),
        ((3.35, 1.7, -0.6), (6.1, 1.5, -2.0)),
        ((3.35, 1.7, 2.8), (8.0, 1.5, 2.9)),
        ((7.2, 1.7, 2.9), (10.2, 1.4, -2.5)),
        ((7.2, 1.7, -0.8), (6.1, 1.4, -2.0)),
        ((7.4, 1.7, -2.0), (-3.0, 1.4, -2.8))]


def level_json():
    e, a = SPAWN
    dx, dz = a[0] - e[0], a[2] - e[2]
    yaw = math.degrees(math.atan2(-dx, -dz))
    cams = {name: cam(e_, a_) for name, (e_, a_) in CAMERAS.items()}
    cams['tour'] = {'fov': 60, 'path': [{'eye': r4(p), 'at': r4(q)} for p, q in TOUR],
                    'seconds_per_point': 2}
    return {
        'name': TITLE,
        'mesh': 'atrium.obj',
        'spawn': {'eye': r4(e), 'yaw_deg': round(yaw, 2), 'pitch_deg': 0},
        'ambient': [0.06, 0.06, 0.06],
        'background': [0, 0, 0],
        'lights': [{'position': r4(p), 'color': r4(c), 'intensity': i} for p, c, i in LIGHTS],
        'cameras': cams,
        'movers': [],
        'render': {'max_depth': 4},
    }


def write_mtl(path):
    write_materials(path, MATERIALS, ['Mirage level "%s" -- generated by %s; do not edit.' % (TITLE, TOOL),
                                      'Kd linear; map_Kd textures are sRGB; mirrors: illum 3, reflectivity Ks;',
                                      'glass: illum 7, Ni index of refraction, Tf transmittance (Kd shows only',
                                      'with --method flat).'],
                    tex_dir='textures/')


def length3(a):
    return math.sqrt(dot(a, a))


def v3(p):
    return '(%s)' % ', '.join(fmt(c) for c in p)


def write_readme(path, J):
    gl_tris = {g: M.group_tris[g] for g in ('glass_wall', 'glass_sphere', 'water')}
    L = []
    w = L.append
    w('# Atrium')
    w('')
    w('An atrium and a side gallery, made to exercise **glass** and')
    w('mirror <-> glass chains: a thick glass wall between the two spaces, a solid')
    w('glass sphere on a pedestal, a water basin with stones and coins on its')
    w('mosaic bottom, two planar mirrors and a small convex one. Every file here,')
    w('this README included, is written by `%s`:' % TOOL)
    w('')
    w('```')
    w('python3 tools/gen_atrium.py          # rewrites levels/atrium/ (byte-identical each run)')
    w('python3 tools/check_atrium.py        # checks the level (exit status 1 on a failure)')
    w('mirage check levels/atrium/atrium.json')
    w('mirage render levels/atrium/atrium.json --camera sphere -o sphere.png')
    w('```')
    w('')
    w("Don't edit the generated files by hand: change the generator and run it again.")
    w('')
    w('## Conventions')
    w('')
    w('Metres, right-handed, y up, floor top at y = 0. The atrium\'s roof underside')
    w('is at y = 4.5 (steel beams below it down to 4.3), the gallery\'s ceiling at')
    w('3.0. The player is a cylinder of radius 0.25 m with the eye at 1.7 m. Walls')
    w('are closed boxes 0.2 m thick reaching 0.1 m into the floor and roof slabs.')
    w('Every solid is a closed mesh wound counter-clockwise seen from outside;')
    w('round objects carry analytic `vn`, boxes do not. The atrium\'s glass roof is')
    w('modelled opaque: frosted panels (`roof_frosted`, glowing faintly through `Ke`')
    w('in lit shading) between dark steel beams.')
    w('')
    w('The file has %d triangles in %d uniquely named groups, %d materials and %d'
      % (M.tris, len(M.groups), len(MATERIALS), len(J['lights'])))
    w('point lights; `render.max_depth` is %d (a solid of glass costs two'
      % J['render']['max_depth'])
    w('specular events: in and out).')
    w('')
    w('## Floor plan (interior sizes, between wall faces)')
    w('')
    w('| space | x | z | size | floor / walls |')
    w('|---|---|---|---|---|')
    w('| **atrium** | -6.0 ... 6.0 | -5.0 ... 5.0 | 12.0 x 10.0 m, 4.5 m high | travertine tiles / sandstone ashlar |')
    w('| **gallery** | 6.2 ... 10.2 | -5.0 ... 5.0 | 4.0 x 10.0 m, 3.0 m high | parquet / green-grey plaster |')
    w('')
    w('The partition between them is the wall x = 6.0 ... 6.2. It holds:')
    w('')
    w('- the **doorway**, z %g ... %g (%.1f m wide), %.1f m tall, with a stone'
      % (DOOR_Z[0], DOOR_Z[1], DOOR_Z[1] - DOOR_Z[0], DOOR_TOP))
    w('  threshold;')
    w('- the opening of the **glass wall**, z %g ... %g, y %g ... %g, filled by'
      % (WIN_Z[0], WIN_Z[1], WIN_Y[0], WIN_Y[1]))
    w('  the pane and its steel frame.')
    w('')
    w('```')
    w('  z=-5  +-------------------------------------+--------------+')
    w('        | plant    [ mural ]           plant  | vase   plant |')
    w('        |  mirror   (sphere)         bench  [glass]  mirror  |')
    w('        |  west                              [wall ]  east   |')
    w('        |  col        +---------+       col  |      bench   |')
    w('        |  bench      |  basin  |     bench   door   shelf   |')
    w('        |  col        +---------+       col  |              |')
    w('        | plant  [land]        (convex) plant|        plant |')
    w('  z=+5  +-------------------------------------+--------------+')
    w('       x=-6                                 x=6           x=10.2')
    w('```')
    w('')
    w('## Glass (each its own group and material)')
    w('')
    w('| group | geometry | material |')
    w('|---|---|---|')
    w('| `glass_wall` | closed box x %g ... %g, y %g ... %g, z %g ... %g: 3.0 m wide x 2.4 m tall x 0.10 m thick, flat faces (no `vn`), %d triangles | `glass_wall`: illum 7, Ni 1.5, Tf 0.95 0.98 0.97 |'
      % (GLASS_LO[0], GLASS_HI[0], GLASS_LO[1], GLASS_HI[1], GLASS_LO[2], GLASS_HI[2], gl_tris['glass_wall']))
    w('| `glass_sphere` | closed UV sphere, centre %s, radius %g, %d x %d segments, analytic outward `vn`, %d triangles; its bottom is %g m above the top of `pedestal_sphere` (y %g) | `glass_sphere`: illum 7, Ni 1.5, Tf 1 1 1 |'
      % (v3(SPHERE_C), SPHERE_R, SPHERE_SEG, SPHERE_RINGS, gl_tris['glass_sphere'], SPHERE_GAP, PED_H))
    cx, cz = BASIN_C
    ix, iz = BASIN_IN
    w('| `water` | one horizontal plane y = %g over exactly the basin\'s inner opening x %g ... %g, z %g ... %g (2.5 x 1.5 m), 8 x 5 quads, %d triangles, geometric normal up (+y), no `vn` | `water`: illum 7, Ni 1.33, Tf 0.8 0.92 0.95 |'
      % (WATER_Y, cx - ix, cx + ix, cz - iz, cz + iz, gl_tris['water']))
    w('')
    w('All glass has Kd 0.7 0.8 0.8 (water 0.55 0.72 0.78): that is what')
    w('`--method flat` shows. The sphere and the pane are watertight volumes (every')
    w('edge shared by exactly two faces, positive signed volume); the water is a')
    w('surface: below it is water, above it air.')
    w('')
    w('- The **glass wall** stands in the partition; its frame (`frame_glass_wall`,')
    w('  dark steel) has jambs filling the opening up to 1 mm short of the pane\'s')
    w('  edges and stops on both faces that overlap the pane by 2 cm, 1 mm clear of')
    w('  it, so no frame touches the glass. Behind it (seen from the atrium): the')
    w('  gallery, with paintings, a bookshelf, a vase on a pedestal and the east')
    w('  mirror.')
    w('- The **sphere** stands on `pedestal_sphere` (0.45 m square, %g m high) at'
      % PED_H)
    w('  x %g, z %g, with the mural (a rainbow checker with a ring and a diagonal'
      % SPHERE_C_XZ)
    w('  band) on the north wall behind it.')
    w('- The **basin** (`basin`: granite walls 0.2 m thick, y 0 ... %g, coping to %g;'
      % (BASIN_TOP, RIM))
    w('  `basin_floor`: mosaic top at y %g, so the inner depth is 0.5 m) is centred'
      % BASIN_FLOOR)
    w('  at x %g, z %g, outer 2.9 x 1.9 m. `basin_stones` lies on its bottom: nine'
      % BASIN_C)
    w('  pebbles, six coins and three small blocks.')
    w('')
    w('## Mirrors (`illum 3`, Kd 0.04, Ks 0.9, Ns 1000)')
    w('')
    w('| group | kind | centre | normal | size (w x h, bottom) |')
    w('|---|---|---|---|---|')
    for mi in MIRRORS:
        extra = ''
        if mi['kind'] == 'convex':
            extra = '; cylinder radius %g about the vertical axis x %g, z %g, +-%g deg' % (
                mi['radius'], mi['axis'][0], mi['axis'][1], mi['half_deg'])
        w('| `%s` | %s | %s | %s | %g x %g, %g%s |' % (mi['group'], mi['kind'], v3(mi['centre']),
                                                      v3(mi['normal']), mi['width'], mi['height'],
                                                      mi['bottom'], extra))
    w('')
    w('The planar mirrors are single rectangles (2 triangles, exactly planar), 2 cm')
    w('off their walls; their frames (`frame_*`) run from 1 cm inside the wall to')
    w('1 cm in front of the glass and overlap its edge by 1 cm, sealing the gap.')
    w('`mirror_atrium_west` sees the glass sphere (and, across the atrium, the')
    w('glass wall); `mirror_gallery_east` faces the glass wall from the gallery and')
    w('is seen through it from the atrium (camera `glass_wall`). The convex mirror')
    w('(24 strips, smooth `vn` into the room) hangs on the atrium\'s south wall; its')
    w('frame is two gilt caps over its footprint and two side battens.')
    w('')
    w('## Lights')
    w('')
    w('%d point lights, `ambient` %g:' % (len(J['lights']), J['ambient'][0]))
    w('')
    for L_ in J['lights']:
        w('- %s, intensity %g' % (v3(L_['position']), L_['intensity']))
    w('')
    w('The atrium\'s four hang 5 cm under glowing pendant dishes (`lamp_atrium_*`),')
    w('the gallery\'s two under ceiling roses (`lamp_gallery_*`); no lamp encloses')
    w('its light.')
    w('')
    w('## Cameras')
    w('')
    w('| name | eye -> at | shows |')
    w('|---|---|---|')
    def view(name, normal):
        e, a = CAMERAS[name]
        d = norm(sub(a, e))
        return length3(sub(a, e)), math.degrees(math.acos(abs(dot(d, normal))))

    gw_d, gw_a = view('glass_wall', (1, 0, 0))
    gg_d, gg_a = view('glass_grazing', (1, 0, 0))
    w_d, w_a = view('water', (0, 1, 0))
    wg_d, wg_a = view('water_grazing', (0, 1, 0))
    sp_d, _ = view('sphere', (0, 1, 0))
    shows = {
        'glass_wall': 'the glass wall, %.1f m away, %.0f deg off its normal; through it the gallery and '
                      'its east mirror' % (gw_d, gw_a),
        'glass_grazing': 'the glass wall %.0f deg from its normal, where Fresnel reflection is strong'
                         % gg_a,
        'sphere': 'the glass sphere, its centre %.2f m away, the mural behind it' % sp_d,
        'water': 'down into the basin, %.0f deg from the vertical: water, mosaic, stones and coins' % w_a,
        'water_grazing': 'low over the water (eye %g m), %.0f deg from its normal' % (CAMERAS['water_grazing'][0][1],
                                                                                   wg_a),
        'mirror_glass': 'the west mirror, 15 deg off its normal, showing the glass sphere on its pedestal '
                        'and, across the atrium, the glass wall',
        'gallery_mirror': 'the gallery\'s east mirror showing the glass wall behind the viewer and the '
                          'atrium through it (the sphere beyond is past max_depth 4: black)',
        'atrium': 'an overview of the atrium from above its south-west quarter',
    }
    w('| spawn | %s, yaw %g deg | the basin |' % (v3(J['spawn']['eye']), J['spawn']['yaw_deg']))
    for name, c in J['cameras'].items():
        if 'path' in c:
            w('| `%s` | %d points, %g s each | atrium -> sphere -> glass wall -> doorway -> gallery -> the glass from behind |'
              % (name, len(c['path']), c['seconds_per_point']))
        else:
            w('| `%s` | %s -> %s | %s |' % (name, v3(c['eye']), v3(c['at']), shows.get(name, '')))
    w('')
    w('Every eye is inside the building and at least 0.3 m from every surface;')
    w('the tour is walkable by the player cylinder (`tools/check_atrium.py`).')
    w('')
    w('## Textures')
    w('')
    w('8-bit RGB PNGs, procedural, made by the generator from a fixed integer hash')
    w('(no external data), side in pixels:')
    w('')
    for n_, _, s_ in TEXTURES:
        w('- `%s.png` (%d)' % (n_, s_))
    w('')
    w('Floors and walls use world-scaled UVs; each painting shows its picture once')
    w('across its canvas.')
    w('')
    w('## Licence')
    w('')
    w('The same as the project: MIT. The generated files contain no third-party')
    w('material.')
    with open(path, 'w', newline='\n') as f:
        f.write('\n'.join(L) + '\n')


def main(argv):
    out = os.path.join(ROOT, 'levels', 'atrium')
    if len(argv) > 1:
        if len(argv) == 3 and argv[1] == '--out':
            out = argv[2]
        else:
            sys.stderr.write('usage: gen_atrium.py [--out DIR]\n')
            return 2
    os.makedirs(os.path.join(out, 'textures'), exist_ok=True)
    build()
    M.write(os.path.join(out, 'atrium.obj'), 'atrium.mtl')
    write_mtl(os.path.join(out, 'atrium.mtl'))
    J = level_json()
    with open(os.path.join(out, 'atrium.json'), 'w', newline='\n') as f:
        json.dump(J, f, indent=2)
        f.write('\n')
    write_readme(os.path.join(out, 'README.md'), J)
    used = {m['tex'] for m in MATERIALS.values() if m['tex']}
    for name, fn, size in TEXTURES:
        if name in used:
            write_png(os.path.join(out, 'textures', name + '.png'), size, size, fn(size))
    print('atrium: %d triangles, %d groups, %d materials, %d lights, %d mirrors -> %s'
          % (M.tris, len(M.groups), len(MATERIALS), len(LIGHTS), len(MIRRORS), out))
    for g in ('glass_wall', 'glass_sphere', 'water'):
        print('  %s: %d triangles' % (g, M.group_tris[g]))
    for mi in MIRRORS:
        print('  %s (%s): centre %s normal %s %gx%g m' % (mi['group'], mi['kind'], mi['centre'],
                                                       mi['normal'], mi['width'], mi['height']))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
