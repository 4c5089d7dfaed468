"""Shared by the level checkers (tools/check_obj.py, check_funhouse.py,
check_atrium.py): the failure list, vector helpers, the OBJ/MTL/PNG parsers
and the ray and distance queries over a level's triangles. Standard library
only.
"""
import collections
import math
import struct
import zlib

FAIL = []


def fail(msg):
    FAIL.append(msg)
    print('FAIL: ' + msg)


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a):
    return math.sqrt(dot(a, a))


def norm(a):
    ln = length(a)
    return (a[0] / ln, a[1] / ln, a[2] / ln)


# ---------------------------------------------------------------- parsing


STD_MTL_KEYS = {'newmtl', 'Ka', 'Kd', 'Ks', 'Ke', 'Ns', 'Ni', 'd', 'Tr', 'Tf', 'illum',
                'map_Kd', 'map_Ka', 'map_Ks', 'map_Ns', 'map_d', 'map_bump', 'bump', 'disp'}


def parse_mtl(path):
    mats, cur = {}, None
    for ln, line in enumerate(open(path), 1):
        w = line.split()
        if not w or w[0].startswith('#'):
            continue
        if w[0] not in STD_MTL_KEYS:
            fail('%s:%d: non-standard key %s' % (path, ln, w[0]))
        if w[0] == 'newmtl':
            cur = w[1]
            if cur in mats:
                fail('%s:%d: material %s defined twice' % (path, ln, cur))
            mats[cur] = {}
        elif cur is not None:
            mats[cur][w[0]] = w[1:]
    return mats


def check_decimals(tok, where):
    try:
        v = float(tok)
    except ValueError:
        fail('%s: not a number %r' % (where, tok))
        return 0.0
    if not math.isfinite(v):
        fail('%s: non-finite %r' % (where, tok))
    if '.' in tok and len(tok.split('.')[1].rstrip()) > 5:
        fail('%s: more than 5 decimals %r' % (where, tok))
    if 'e' in tok.lower():
        fail('%s: exponent notation %r' % (where, tok))
    return v


# One triangle: group and material names, vertex indices, UV and normal
# indices (None where the face has none) and its OBJ line.
Face = collections.namedtuple('Face', 'group mat v t n line')


def parse_obj(path, triangles_only=False):
    """Returns V, VT, VN, faces [Face] (fan-triangulated), groups_seen,
    mtllib. triangles_only: a face of other than 3 corners is a failure."""
    V, VT, VN = [], [], []
    faces = []
    groups_seen = []
    group, mat = 'default', None
    mtllib = None
    raw_faces = []
    for ln, line in enumerate(open(path), 1):
        w = line.split()
        if not w or w[0].startswith('#'):
            continue
        where = '%s:%d' % (path, ln)
        if w[0] == 'v':
            V.append(tuple(check_decimals(t, where) for t in w[1:4]))
        elif w[0] == 'vt':
            VT.append(tuple(check_decimals(t, where) for t in w[1:3]))
        elif w[0] == 'vn':
            VN.append(tuple(check_decimals(t, where) for t in w[1:4]))
        elif w[0] in ('g', 'o'):
            group = ' '.join(w[1:])
            groups_seen.append((group, ln))
        elif w[0] == 'usemtl':
            mat = w[1]
        elif w[0] == 'mtllib':
            mtllib = w[1]
        elif w[0] == 'f':
            raw_faces.append((group, mat, w[1:], ln))
        elif w[0] == 's':
            pass
        else:
            fail('%s: unexpected OBJ statement %s' % (where, w[0]))
    for group, mat, toks, ln in raw_faces:
        vis, tis, nis = [], [], []
        for t in toks:
            p = t.split('/')
            idx = []
            for k, arr in enumerate((V, VT, VN)):
                if k < len(p) and p[k] != '':
                    i = int(p[k])
                    i = i - 1 if i > 0 else len(arr) + i
                    if not 0 <= i < len(arr):
                        fail('%s:%d: index %s out of range' % (path, ln, t))
                        i = 0
                    idx.append(i)
                else:
                    idx.append(None)
            vis.append(idx[0])
            tis.append(idx[1])
            nis.append(idx[2])
        if triangles_only and len(vis) != 3:
            fail('%s:%d: face with %d corners (the generator writes triangles)' % (path, ln, len(vis)))
        for k in range(1, len(vis) - 1):      # fan triangulation
            faces.append(Face(group, mat, (vis[0], vis[k], vis[k + 1]),
                              (tis[0], tis[k], tis[k + 1]), (nis[0], nis[k], nis[k + 1]), ln))
    return V, VT, VN, faces, groups_seen, mtllib


def png_info(path):
    data = open(path, 'rb').read()
    if data[:8] != b'\x89PNG\r\n\x1a\n':
        return None
    w, h, depth, ctype = struct.unpack('>IIBB', data[16:26])
    # check the IDAT decompresses to the right size
    pos, idat = 8, b''
    while pos < len(data):
        ln, = struct.unpack('>I', data[pos:pos + 4])
        tag = data[pos + 4:pos + 8]
        if tag == b'IDAT':
            idat += data[pos + 8:pos + 8 + ln]
        pos += 12 + ln
    ok = len(zlib.decompress(idat)) == h * (1 + 3 * w)
    return w, h, depth, ctype, ok


# ---------------------------------------------------------------- geometry


def ray_tri(o, d, a, b, c):
    e1, e2 = sub(b, a), sub(c, a)
    p = cross(d, e2)
    det = dot(e1, p)
    if abs(det) < 1e-12:
        return None
    inv = 1.0 / det
    s = sub(o, a)
    u = dot(s, p) * inv
    if u < 0 or u > 1:
        return None
    q = cross(s, e1)
    v = dot(d, q) * inv
    if v < 0 or u + v > 1:
        return None
    t = dot(e2, q) * inv
    return t if t > 1e-9 else None


def closest_on_tri(p, a, b, c):
    ab, ac, ap = sub(b, a), sub(c, a), sub(p, a)
    d1, d2 = dot(ab, ap), dot(ac, ap)
    if d1 <= 0 and d2 <= 0:
        return a
    bp = sub(p, b)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    if d3 >= 0 and d4 <= d3:
        return b
    vc = d1 * d4 - d3 * d2
    if vc <= 0 and d1 >= 0 and d3 <= 0:
        return add(a, mul(ab, d1 / (d1 - d3)))
    cp = sub(p, c)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    if d6 >= 0 and d5 <= d6:
        return c
    vb = d5 * d2 - d1 * d6
    if vb <= 0 and d2 >= 0 and d6 <= 0:
        return add(a, mul(ac, d2 / (d2 - d6)))
    va = d3 * d6 - d5 * d4
    if va <= 0 and (d4 - d3) >= 0 and (d5 - d6) >= 0:
        return add(b, mul(sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))))
    den = 1.0 / (va + vb + vc)
    return add(a, add(mul(ab, vb * den), mul(ac, vc * den)))


class Grid:
    """Triangles binned on an xz grid for distance queries."""

    def __init__(self, tris, cell=0.5):
        self.cell = cell
        self.bins = {}
        self.tris = tris
        for i, (a, b, c) in enumerate(tris):
            x0 = min(a[0], b[0], c[0]); x1 = max(a[0], b[0], c[0])
            z0 = min(a[2], b[2], c[2]); z1 = max(a[2], b[2], c[2])
            for ix in range(int(math.floor(x0 / cell)), int(math.floor(x1 / cell)) + 1):
                for iz in range(int(math.floor(z0 / cell)), int(math.floor(z1 / cell)) + 1):
                    self.bins.setdefault((ix, iz), []).append(i)

    def near(self, p, r):
        seen = set()
        c = self.cell
        for ix in range(int(math.floor((p[0] - r) / c)), int(math.floor((p[0] + r) / c)) + 1):
            for iz in range(int(math.floor((p[2] - r) / c)), int(math.floor((p[2] + r) / c)) + 1):
                for i in self.bins.get((ix, iz), ()):
                    if i not in seen:
                        seen.add(i)
                        yield i

    def min_dist(self, p, r):
        best, arg = r, None
        for i in self.near(p, r):
            a, b, c = self.tris[i]
            dd = length(sub(p, closest_on_tri(p, a, b, c)))
            if dd < best:
                best, arg = dd, i
        return best, arg
