"""Shared by the level generators (tools/gen_gallery.py, gen_funhouse.py,
gen_atrium.py): vector helpers, a fixed-seed LCG, the PNG writer and value
noise for procedural textures, the OBJ builder, and the solids built on it
(boxes, slabs, surfaces of revolution). Standard library only and
deterministic, so every generator writes byte-identical files on every run.

Conventions: metres, right-handed, y up; rotation matrices are tuples of
rows. Every triangle is oriented against an explicit outward direction, so
its winding cannot depend on the order its corners were listed in.
"""
import math
import struct
import zlib

# --------------------------------------------------------------------------
# small vector helpers
# --------------------------------------------------------------------------


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    ln = math.sqrt(dot(a, a))
    return (a[0] / ln, a[1] / ln, a[2] / ln)


IDENT = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))   # rows


def mat_apply(m, p):
    return (dot(m[0], p), dot(m[1], p), dot(m[2], p))


def mat_mul(a, b):
    cols = [(b[0][j], b[1][j], b[2][j]) for j in range(3)]
    return tuple(tuple(dot(a[i], cols[j]) for j in range(3)) for i in range(3))


def rot_y(deg):
    """Right-handed rotation about +y: local +z turns towards +x for deg > 0
    (so a piece whose front is local +z faces direction (sin, 0, cos))."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def rot_x(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def rot_z(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def yaw_towards(frm, to):
    """rot_y angle that turns local +z towards the point `to` (x, z)."""
    return math.degrees(math.atan2(to[0] - frm[0], to[1] - frm[1]))


class LCG:
    """Numerical Recipes LCG; fixed seed -> fixed details."""

    def __init__(self, seed):
        self.s = seed & 0xffffffff

    def next(self):
        self.s = (1664525 * self.s + 1013904223) & 0xffffffff
        return self.s / 4294967296.0

    def uniform(self, a, b):
        return a + (b - a) * self.next()



# --------------------------------------------------------------------------
# PNG writer and value noise
# --------------------------------------------------------------------------


def write_png(path, w, h, pix):
    """pix: list of h rows, each a list of w (r, g, b) floats in 0..1
    (stored values: the engine sRGB-decodes map_Kd in lit mode)."""
    raw = bytearray()
    for row in pix:
        raw.append(0)
        for r, g, b in row:
            raw.append(max(0, min(255, int(r * 255.0 + 0.5))))
            raw.append(max(0, min(255, int(g * 255.0 + 0.5))))
            raw.append(max(0, min(255, int(b * 255.0 + 0.5))))

    def chunk(tag, data):
        return (struct.pack('>I', len(data)) + tag + data +
                struct.pack('>I', zlib.crc32(tag + data) & 0xffffffff))

    png = (b'\x89PNG\r\n\x1a\n' +
           chunk(b'IHDR', struct.pack('>IIBBBBB', w, h, 8, 2, 0, 0, 0)) +
           chunk(b'IDAT', zlib.compress(bytes(raw), 9)) +
           chunk(b'IEND', b''))
    with open(path, 'wb') as f:
        f.write(png)


def ihash(ix, iy, seed):
    h = (ix * 374761393 + iy * 668265263 + seed * 982451653 + 0x9e3779b9) & 0xffffffff
    h = ((h ^ (h >> 13)) * 1274126177) & 0xffffffff
    h = ((h ^ (h >> 16)) * 2246822519) & 0xffffffff
    h ^= h >> 15
    return h / 4294967296.0


class PNoise:
    """Periodic value noise on a pu x pv lattice over the unit square, so
    textures built from it tile seamlessly."""

    def __init__(self, pu, pv, seed):
        self.pu, self.pv = pu, pv
        self.t = [[ihash(i, j, seed) for i in range(pu)] for j in range(pv)]

    def at(self, u, v):
        x = (u % 1.0) * self.pu
        y = (v % 1.0) * self.pv
        ix, iy = int(x), int(y)
        fx, fy = x - ix, y - iy
        fx = fx * fx * (3 - 2 * fx)
        fy = fy * fy * (3 - 2 * fy)
        ix0, iy0 = ix % self.pu, iy % self.pv
        ix1, iy1 = (ix + 1) % self.pu, (iy + 1) % self.pv
        r0, r1 = self.t[iy0], self.t[iy1]
        a = r0[ix0] + (r0[ix1] - r0[ix0]) * fx
        b = r1[ix0] + (r1[ix1] - r1[ix0]) * fx
        return a + (b - a) * fy


class FBM:
    def __init__(self, pu, pv, octaves, seed):
        self.o = [PNoise(pu << k, pv << k, seed + 17 * k) for k in range(octaves)]

    def at(self, u, v):
        s, amp, tot = 0.0, 1.0, 0.0
        for n in self.o:
            s += n.at(u, v) * amp
            tot += amp
            amp *= 0.5
        return s / tot



# --------------------------------------------------------------------------
# OBJ builder
# --------------------------------------------------------------------------


def fmt(x):
    s = '%.5f' % x
    if '.' in s:
        s = s.rstrip('0').rstrip('.')
    if s in ('-0', ''):
        s = '0'
    return s


def write_mtl(path, materials, header, tex_dir='', textured=True):
    """An MTL of `materials` (name -> kd, ks/ns or None, and optional ke, ni,
    tf, illum, tex), in name order, after the comment lines `header`;
    map_Kd is tex_dir + tex + '.png' (textured=False leaves them out)."""
    with open(path, 'w', newline='\n') as f:
        for line in header:
            f.write('# %s\n' % line)
        for name in sorted(materials):
            mt = materials[name]
            f.write('\nnewmtl %s\n' % name)
            f.write('Kd %s\n' % ' '.join(fmt(c) for c in mt['kd']))
            if mt['ks'] is not None:
                f.write('Ks %s\n' % ' '.join(fmt(c) for c in mt['ks']))
                f.write('Ns %s\n' % fmt(mt['ns']))
            else:
                f.write('Ks 0 0 0\n')
            if mt.get('ke') is not None:
                f.write('Ke %s\n' % ' '.join(fmt(c) for c in mt['ke']))
            if mt.get('ni') is not None:
                f.write('Ni %s\n' % fmt(mt['ni']))
            if mt.get('tf') is not None:
                f.write('Tf %s\n' % ' '.join(fmt(c) for c in mt['tf']))
            f.write('illum %d\n' % mt['illum'])
            if mt.get('tex') and textured:
                f.write('map_Kd %s%s.png\n' % (tex_dir, mt['tex']))


class Mesh:
    """A Wavefront OBJ under construction: shared positions, UVs and normals,
    named groups of material runs; title and tool go into its header.
    materials: the generator's table, name -> {'scale': metres per texture
    repeat, 'tex': texture name or None, ...}; it may still be filling."""

    def __init__(self, title, tool, materials):
        self.title, self.tool, self.materials = title, tool, materials
        self.v, self.vt, self.vn = {}, {}, {}
        self.vl, self.vtl, self.vnl = [], [], []
        self.groups = []          # [name, [(mat, [face])]]
        self.names = set()
        self.tris = 0
        self.group_tris = {}

    def _idx(self, table, lst, key):
        i = table.get(key)
        if i is None:
            lst.append(key)
            i = len(lst)
            table[key] = i
        return i

    def group(self, name):
        assert name not in self.names, 'duplicate group ' + name
        self.names.add(name)
        self.groups.append([name, []])
        self.group_tris[name] = 0

    def tri(self, mat, pts, out, uvs=None, nrms=None):
        """Adds one triangle, wound counter-clockwise seen from the side
        `out` points to."""
        assert mat in self.materials, mat
        keys = [tuple(fmt(c) for c in p) for p in pts]
        q = [tuple(float(c) for c in k) for k in keys]
        n = cross(sub(q[1], q[0]), sub(q[2], q[0]))
        area2 = math.sqrt(dot(n, n))
        if area2 < 1e-9:
            raise ValueError('degenerate triangle %r' % (pts,))
        order = [0, 1, 2]
        if dot(n, out) < 0:
            order = [0, 2, 1]
        face = []
        for k in order:
            vi = self._idx(self.v, self.vl, keys[k])
            ti = ni = None
            if uvs is not None:
                ti = self._idx(self.vt, self.vtl, (fmt(uvs[k][0]), fmt(uvs[k][1])))
            if nrms is not None:
                nn = norm(nrms[k])
                ni = self._idx(self.vn, self.vnl, tuple(fmt(c) for c in nn))
            face.append((vi, ti, ni))
        g = self.groups[-1][1]
        if not g or g[-1][0] != mat:
            g.append((mat, []))
        g[-1][1].append(face)
        self.tris += 1
        self.group_tris[self.groups[-1][0]] += 1

    def quad(self, mat, pts, out, uvs=None, nrms=None):
        """pts in cyclic order (either sense)."""
        self.tri(mat, (pts[0], pts[1], pts[2]), out,
                 None if uvs is None else (uvs[0], uvs[1], uvs[2]),
                 None if nrms is None else (nrms[0], nrms[1], nrms[2]))
        self.tri(mat, (pts[0], pts[2], pts[3]), out,
                 None if uvs is None else (uvs[0], uvs[2], uvs[3]),
                 None if nrms is None else (nrms[0], nrms[2], nrms[3]))

    def write(self, path, mtl_name):
        with open(path, 'w', newline='\n') as f:
            f.write('# Mirage level "%s" -- generated by %s; do not edit.\n' % (self.title, self.tool))
            f.write('# metres, right-handed, y up; %d triangles\n' % self.tris)
            f.write('mtllib %s\n' % mtl_name)
            for k in self.vl:
                f.write('v %s %s %s\n' % k)
            for k in self.vtl:
                f.write('vt %s %s\n' % k)
            for k in self.vnl:
                f.write('vn %s %s %s\n' % k)
            for name, runs in self.groups:
                f.write('g %s\n' % name)
                for mat, faces in runs:
                    f.write('usemtl %s\n' % mat)
                    for face in faces:
                        parts = []
                        for vi, ti, ni in face:
                            if ti is None and ni is None:
                                parts.append('%d' % vi)
                            elif ni is None:
                                parts.append('%d/%d' % (vi, ti))
                            elif ti is None:
                                parts.append('%d//%d' % (vi, ni))
                            else:
                                parts.append('%d/%d/%d' % (vi, ti, ni))
                        f.write('f %s\n' % ' '.join(parts))


# --------------------------------------------------------------------------
# solids
# --------------------------------------------------------------------------

BOX_FACES = [
    ((-1, 0, 0), ((0, 0, 0), (0, 0, 1), (0, 1, 1), (0, 1, 0))),
    ((1, 0, 0), ((1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0))),
    ((0, -1, 0), ((0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1))),
    ((0, 1, 0), ((0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1))),
    ((0, 0, -1), ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0))),
    ((0, 0, 1), ((0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))),
]


class Solids:
    """Solids added to one Mesh, textured by its materials table."""

    def __init__(self, mesh):
        self.mesh = mesh
        self.materials = mesh.materials

    def planar_uv(self, matname, p, n):
        """World-scaled UV: walls u along the wall (left to right seen from the
        front), v = height; floors/ceilings u = x, v = -z."""
        s = self.materials[matname]['scale']
        if abs(n[1]) > 0.7:
            return (p[0] / s, -p[2] / s)
        r = (n[2], 0.0, -n[0])        # up x n
        ln = math.hypot(r[0], r[2])
        r = (r[0] / ln, 0.0, r[2] / ln)
        return (dot(p, r) / s, p[1] / s)

    def textured(self, matname):
        return self.materials[matname]['tex'] is not None

    def flat_quad(self, mat, pts, out):
        uvs = [self.planar_uv(mat, p, out) for p in pts] if self.textured(mat) else None
        self.mesh.quad(mat, pts, out, uvs)

    def box(self, mat, lo, hi, m=IDENT, t=(0.0, 0.0, 0.0)):
        """Closed box [lo, hi] in local coordinates, placed by rotation m then
        translation t. mat: a material name or f(centre, normal) -> name.
        Flat shading (no vn)."""
        assert all(hi[k] > lo[k] for k in range(3)), (lo, hi)
        for n, corners in BOX_FACES:
            pts = [add(mat_apply(m, tuple(hi[k] if c[k] else lo[k] for k in range(3))), t)
                   for c in corners]
            wn = mat_apply(m, n)
            cen = mul(add(add(pts[0], pts[1]), add(pts[2], pts[3])), 0.25)
            mn = mat(cen, wn) if callable(mat) else mat
            self.flat_quad(mn, pts, wn)

    def grid_slab(self, mat, xs, zs, y0, y1):
        """Axis-aligned slab whose top, bottom and sides are split at the cut
        coordinates xs, zs, so neighbouring slabs that share a cut share whole
        edges (no T-junctions on walkable surfaces)."""
        for i in range(len(xs) - 1):
            for j in range(len(zs) - 1):
                a, b, c, d = xs[i], xs[i + 1], zs[j], zs[j + 1]
                self.flat_quad(mat, [(a, y1, c), (b, y1, c), (b, y1, d), (a, y1, d)], (0, 1, 0))
                self.flat_quad(mat, [(a, y0, c), (b, y0, c), (b, y0, d), (a, y0, d)], (0, -1, 0))
        for i in range(len(xs) - 1):
            a, b = xs[i], xs[i + 1]
            for z, s in ((zs[0], -1), (zs[-1], 1)):
                self.flat_quad(mat, [(a, y0, z), (b, y0, z), (b, y1, z), (a, y1, z)], (0, 0, s))
        for j in range(len(zs) - 1):
            c, d = zs[j], zs[j + 1]
            for x, s in ((xs[0], -1), (xs[-1], 1)):
                self.flat_quad(mat, [(x, y0, c), (x, y0, d), (x, y1, d), (x, y1, c)], (s, 0, 0))

    def lathe(self, mat, prof, seg, m=IDENT, t=(0.0, 0.0, 0.0), normals=None, crease=40.0):
        """Surface of revolution about local +y. prof: [(r, y)] running
        bottom -> outside -> top (so the outward side is to the right of the
        direction of travel in the (r, y) half-plane); r = 0 ends close it.
        normals: optional exact (nr, ny) per profile point; otherwise smooth
        where neighbouring profile segments bend less than `crease` degrees."""
        assert not self.textured(mat), 'lathe materials carry no UVs: ' + mat
        segs = []
        for k in range(len(prof) - 1):
            (r0, y0), (r1, y1) = prof[k], prof[k + 1]
            dr, dy = r1 - r0, y1 - y0
            ln = math.hypot(dr, dy)
            segs.append(None if ln < 1e-9 else (dy / ln, -dr / ln))
        cosc = math.cos(math.radians(crease))
        ends = []
        for k, sn in enumerate(segs):
            if sn is None:
                ends.append(None)
                continue
            e = []
            for nb, pk in ((k - 1, k), (k + 1, k + 1)):
                if normals is not None:
                    e.append(normals[pk])
                    continue
                o = segs[nb] if 0 <= nb < len(segs) else None
                if o is not None and sn[0] * o[0] + sn[1] * o[1] > cosc:
                    a = (sn[0] + o[0], sn[1] + o[1])
                    la = math.hypot(*a)
                    e.append((a[0] / la, a[1] / la))
                else:
                    e.append(sn)
            ends.append(e)

        def P(r, y, a):
            return add(mat_apply(m, (r * math.cos(a), y, r * math.sin(a))), t)

        def N(nr, ny, a):
            return mat_apply(m, (nr * math.cos(a), ny, nr * math.sin(a)))

        M = self.mesh
        for s in range(seg):
            a0 = 2 * math.pi * s / seg
            a1 = 2 * math.pi * (s + 1) / seg
            am = 0.5 * (a0 + a1)
            for k, sn in enumerate(segs):
                if sn is None:
                    continue
                (r0, y0), (r1, y1) = prof[k], prof[k + 1]
                if r0 < 1e-9 and r1 < 1e-9:
                    continue
                n0, n1 = ends[k]
                out = N(sn[0], sn[1], am)
                if r0 < 1e-9:
                    M.tri(mat, (P(0, y0, a0), P(r1, y1, a1), P(r1, y1, a0)), out, None,
                          (N(n0[0], n0[1], am), N(n1[0], n1[1], a1), N(n1[0], n1[1], a0)))
                elif r1 < 1e-9:
                    M.tri(mat, (P(r0, y0, a0), P(r0, y0, a1), P(0, y1, a0)), out, None,
                          (N(n0[0], n0[1], a0), N(n0[0], n0[1], a1), N(n1[0], n1[1], am)))
                else:
                    M.quad(mat, (P(r0, y0, a0), P(r0, y0, a1), P(r1, y1, a1), P(r1, y1, a0)), out, None,
                           (N(n0[0], n0[1], a0), N(n0[0], n0[1], a1),
                            N(n1[0], n1[1], a1), N(n1[0], n1[1], a0)))

    def cylinder(self, mat, r, y0, y1, seg=32, m=IDENT, t=(0.0, 0.0, 0.0)):
        self.lathe(mat, [(0, y0), (r, y0), (r, y1), (0, y1)], seg, m, t)

    def sphere(self, mat, r, centre, seg=32, rings=16, m=IDENT):
        """Closed UV sphere with exact outward vertex normals."""
        prof, nrm = [], []
        for i in range(rings + 1):
            th = math.pi * i / rings
            prof.append((r * math.sin(th), -r * math.cos(th)))
            nrm.append((math.sin(th), -math.cos(th)))
        prof[0] = (0.0, -r)
        prof[-1] = (0.0, r)
        self.lathe(mat, prof, seg, m, centre, normals=nrm)


# --------------------------------------------------------------------------
# level JSON
# --------------------------------------------------------------------------


def place(x, z, yaw=0.0, y=0.0):
    """A piece's rotation and translation: yaw about +y, then (x, y, z)."""
    return rot_y(yaw), (x, y, z)


def r4(v):
    return [round(c, 4) for c in v]


def cam(eye, at, fov=60):
    return {'eye': r4(eye), 'at': r4(at), 'up': [0, 1, 0], 'fov': fov}
