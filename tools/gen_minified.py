#!/usr/bin/env python3
"""Generate tests/data/levels/minified/, the level of tests/test_minified.py:
a fine checkerboard seen, strongly minified, in a convex curved mirror.

A closed diffuse room whose floor and the wall behind the camera carry a
black/white checkerboard of 1.5625 cm checks (checker.png: 256 x 256 texels
of 4 x 4-texel checks, one repeat per metre). Against the far wall stands a
vertical half-cylinder mirror (radius MIRROR_R, floor to MIRROR_Y1, exact
radial vertex normals, Kd 0.04, Ks 0.9, illum 3). The camera `view` sees it
fill most of the frame's height; in it the floor and the checkered wall are
seen from a few metres through a convex mirror (focal length R / 2), so a
check there is a small fraction of a pixel at 480 x 270: the reflection is a
grey blur except near the mirror's foot, where the floor touches the sheet
and its checks are seen at about their direct size.

Standard library only; deterministic (two runs write byte-identical files).
The helpers (OBJ builder, PNG writer) come from tools/levelkit.py.

    python3 tools/gen_minified.py            # writes tests/data/levels/minified/
    python3 tools/gen_minified.py --out DIR  # writes DIR/

Conventions: metres, right-handed, y up, floor at y = 0. The room's faces
are wound towards its inside; the mirror sheet is wound counter-clockwise
seen from the room.
"""
import json
import math
import os
import sys

from levelkit import Mesh, Solids, cam, write_png, write_mtl as write_materials

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEVEL = 'minified'
TOOL = 'tools/gen_minified.py'

ROOM_X, ROOM_Z, ROOM_H = (-2.5, 2.5), (-2.5, 2.5), 2.8
CELL = 0.5                      # floor and wall quads (m)

TEX_N, TEX_CHECK = 256, 4       # texels, texels per check
TEX_SCALE = 1.0                 # metres per texture repeat: checks of 1.5625 cm

MIRROR_C = (0.0, ROOM_Z[0])     # axis (x, z), in the far wall's plane
MIRROR_R = 0.7
MIRROR_Y1 = 2.0
MIRROR_SEG, MIRROR_ROWS = 128, 4

EYE, AT, FOV = (0.3, 1.45, -0.5), (0.0, 0.8, -1.8), 55

LIGHTS = [((0.0, 2.6, 0.6), (1.0, 1.0, 1.0), 6.0),
          ((-1.6, 2.6, 1.8), (1.0, 0.95, 0.9), 4.0)]

MATERIALS = {}


def material(name, kd, ks=None, ns=None, tex=None, illum=2):
    MATERIALS[name] = dict(kd=kd, ks=ks, ns=ns, tex=tex, scale=TEX_SCALE, illum=illum)


material('checker', (1.0, 1.0, 1.0), tex='checker')
material('wall', (0.55, 0.52, 0.48))
material('wall_far', (0.35, 0.45, 0.55))
material('ceiling', (0.7, 0.7, 0.72))
material('cap', (0.3, 0.25, 0.2))
material('silver', (0.04, 0.04, 0.04), (0.9, 0.9, 0.9), 1000, illum=3)

M = Mesh('Minified', TOOL, MATERIALS)
S = Solids(M)


def steps(a, b):
    n = max(1, int(round((b - a) / CELL)))
    return [a + (b - a) * k / n for k in range(n + 1)]


def grid(mat, corner, du, dv, us, vs, inward):
    """Quads over corner + u du + v dv for u, v on the cuts us, vs."""
    for i in range(len(us) - 1):
        for j in range(len(vs) - 1):
            pts = [tuple(corner[k] + u * du[k] + v * dv[k] for k in range(3))
                   for u, v in ((us[i], vs[j]), (us[i + 1], vs[j]), (us[i + 1], vs[j + 1]), (us[i], vs[j + 1]))]
            S.flat_quad(mat, pts, inward)


def room():
    (x0, x1), (z0, z1), h = ROOM_X, ROOM_Z, ROOM_H
    xs, zs, ys = steps(x0, x1), steps(z0, z1), steps(0.0, h)
    M.group('floor')
    grid('checker', (0, 0, 0), (1, 0, 0), (0, 0, 1), xs, zs, (0, 1, 0))
    M.group('ceiling')
    grid('ceiling', (0, h, 0), (1, 0, 0), (0, 0, 1), xs, zs, (0, -1, 0))
    M.group('wall_behind')           # behind the camera, facing the mirror
    grid('checker', (0, 0, z1), (1, 0, 0), (0, 1, 0), xs, ys, (0, 0, -1))
    M.group('wall_far')              # the mirror's wall
    grid('wall_far', (0, 0, z0), (1, 0, 0), (0, 1, 0), xs, ys, (0, 0, 1))
    M.group('walls_side')
    grid('wall', (x0, 0, 0), (0, 0, 1), (0, 1, 0), zs, ys, (1, 0, 0))
    grid('wall', (x1, 0, 0), (0, 0, 1), (0, 1, 0), zs, ys, (-1, 0, 0))


def polar(a, y):
    return (MIRROR_C[0] + MIRROR_R * math.cos(a), y, MIRROR_C[1] + MIRROR_R * math.sin(a))


def mirror():
    """The outside of a vertical half-cylinder, angles 0..180 degrees from +x
    towards +z (bulging into the room), exact radial normals; a flat cap on
    top closes it."""
    M.group('mirror')
    A = [math.pi * k / MIRROR_SEG for k in range(MIRROR_SEG + 1)]
    Y = [MIRROR_Y1 * j / MIRROR_ROWS for j in range(MIRROR_ROWS + 1)]
    for k in range(MIRROR_SEG):
        ka, kb = A[k], A[k + 1]
        na, nb = (math.cos(ka), 0.0, math.sin(ka)), (math.cos(kb), 0.0, math.sin(kb))
        nm = (math.cos(0.5 * (ka + kb)), 0.0, math.sin(0.5 * (ka + kb)))
        for j in range(MIRROR_ROWS):
            M.quad('silver', (polar(ka, Y[j]), polar(kb, Y[j]), polar(kb, Y[j + 1]), polar(ka, Y[j + 1])),
                   nm, None, (na, nb, nb, na))
    M.group('mirror_cap')
    centre = (MIRROR_C[0], MIRROR_Y1, MIRROR_C[1])
    for k in range(0, MIRROR_SEG, 4):
        M.tri('cap', (centre, polar(A[k], MIRROR_Y1), polar(A[k + 4], MIRROR_Y1)), (0, 1, 0))


def tex_checker():
    return [[(1.0, 1.0, 1.0) if ((i // TEX_CHECK) + (j // TEX_CHECK)) % 2 == 0 else (0.0, 0.0, 0.0)
             for i in range(TEX_N)] for j in range(TEX_N)]


def write_mtl(path, textured=True):
    """textured=False: the plain twin, every map_Kd left out (Kd stays)."""
    write_materials(path, MATERIALS, ['Mirage level "Minified" -- generated by %s; do not edit.' % TOOL],
                    textured=textured)


def level_json(name=LEVEL, title='Minified: a fine checkerboard in a convex mirror'):
    return {
        'name': title,
        'mesh': name + '.obj',
        'ambient': [0.15, 0.15, 0.15],
        'background': [0, 0, 0],
        'lights': [{'position': list(p), 'color': list(c), 'intensity': i} for p, c, i in LIGHTS],
        'cameras': {'view': cam(EYE, AT, FOV)},
        'render': {'max_depth': 3},
    }


def main(argv):
    out = os.path.join(ROOT, 'tests', 'data', 'levels', LEVEL)
    if len(argv) > 1:
        if len(argv) == 3 and argv[1] == '--out':
            out = argv[2]
        else:
            sys.stderr.write('usage: gen_minified.py [--out DIR]\n')
            return 2
    os.makedirs(out, exist_ok=True)
    room()
    mirror()
    M.write(os.path.join(out, LEVEL + '.obj'), LEVEL + '.mtl')
    write_mtl(os.path.join(out, LEVEL + '.mtl'))
    with open(os.path.join(out, LEVEL + '.json'), 'w', newline='\n') as f:
        json.dump(level_json(), f, indent=2)
        f.write('\n')
    write_png(os.path.join(out, 'checker.png'), TEX_N, TEX_N, tex_checker())
    # Its plain twin: the same geometry without the texture, so that a test
    # can show the texture decides nothing about the mesh's density.
    plain = LEVEL + '_plain'
    M.write(os.path.join(out, plain + '.obj'), plain + '.mtl')
    write_mtl(os.path.join(out, plain + '.mtl'), textured=False)
    with open(os.path.join(out, plain + '.json'), 'w', newline='\n') as f:
        json.dump(level_json(plain, 'Minified, plain: the same room without its checkerboard'), f, indent=2)
        f.write('\n')
    print('minified: %d triangles (mirror %d), %d materials, %d lights -> %s'
          % (M.tris, M.group_tris['mirror'], len(MATERIALS), len(LIGHTS), out))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
