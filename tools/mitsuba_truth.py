#!/usr/bin/env python3
"""Unlit reference frames from Mitsuba 3, a truth that shares no code with Mirage.

    .venv/bin/python3 tools/mitsuba_truth.py [--levels gallery,funhouse] [--size 480x270]
                                             [--out tests/data/mitsuba]

Every shipped level's named cameras (a path at its first point) are rendered
in DESIGN §1's unlit shading: a diffuse surface shows Kd x texel; a mirror
(1 - Ks) x own + Ks x reflected; glass Tf x refracted (total internal
reflection reflects), inside or outside by the geometric normal against the
ray; a path cut by the level's depth limit shows the last portal's own
shading (mirror (1 - Ks) x own, glass black); a ray that leaves the level
shows the background. Reflection and refraction use interpolated vertex
normals where a material's faces all carry `vn`, else facet normals; where
the interpolated normal and the facet disagree on a side (silhouettes of
smooth surfaces), a mirror reflects by the facet (it lets nothing through)
and glass carries nothing, as Mitsuba's own dielectric does (Mirage refracts
by the facet there: those few pixels are part of what the comparison
measures).

What comes from Mitsuba (scalar_rgb): ray intersection, the perspective
sensor, a box pixel filter over a 4 x 4 stratified sampler without jitter
(the sample positions (i + (k + 0.5) / 4) that `mirage render --aa 4` uses),
and bilinear texture lookup of the texture files read raw. What is this
file's own: the OBJ/MTL and level reading and the integrator below. Nothing
is taken from Mirage's C code.

Each frame goes to OUT/LEVEL/CAMERA.png as a 16-bit RGB PNG of the linear
values (65535 x colour), with OUT/manifest.json recording the size, the
sample count, the Mitsuba version and each level's content hash (SHA-256
over its JSON, OBJ, MTL and texture files), which the accuracy test checks
before it trusts a reference. Run it again whenever a level changes.
"""
import argparse
import hashlib
import json
import math
import os
import struct
import sys
import time
import zlib

SRC = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
LEVELS = ["gallery", "cornell-sphere", "funhouse", "atrium"]
SPP_SIDE = 4

# ----------------------------------------------------------------------------------
# reading a level (DESIGN §2), independently of engine/level
# ----------------------------------------------------------------------------------


def level_files(level_dir, doc):
    """Every file a level is made of: its JSON, OBJ, the MTLs it names and their textures."""
    files = [os.path.join(level_dir, os.path.basename(level_dir) + ".json")]
    obj = os.path.join(level_dir, doc["mesh"])
    files.append(obj)
    for mtl in mtl_names(obj):
        files.append(mtl)
        files.extend(sorted(set(t for t in textures_of(mtl))))
    return files


def level_hash(level_dir):
    with open(os.path.join(level_dir, os.path.basename(level_dir) + ".json")) as f:
        doc = json.load(f)
    h = hashlib.sha256()
    for p in level_files(level_dir, doc):
        with open(p, "rb") as f:
            data = f.read()
        h.update(os.path.relpath(p, level_dir).encode() + b"\0" + struct.pack("<Q", len(data)) + data)
    return h.hexdigest()


def mtl_names(obj_path):
    out = []
    with open(obj_path) as f:
        for line in f:
            if line.startswith("mtllib"):
                out.append(os.path.join(os.path.dirname(obj_path), line.split(None, 1)[1].strip()))
    return out


def textures_of(mtl_path):
    with open(mtl_path) as f:
        for line in f:
            w = line.split()
            if w and w[0] == "map_Kd":
                yield os.path.join(os.path.dirname(mtl_path), w[-1])


def number(tok):
    """A float; a lone trailing '.' after a number (CornellBox-Sphere) is read as the number."""
    try:
        return float(tok)
    except ValueError:
        if tok.endswith(".") and tok[:-1]:
            return float(tok[:-1])
        raise


def read_mtl(path):
    mats, cur = {}, None
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w or w[0].startswith("#"):
                continue
            if w[0] == "newmtl":
                cur = mats.setdefault(w[1], {"Kd": [0.8, 0.8, 0.8], "Ks": [0, 0, 0], "illum": 2, "Ni": 0.0,
                                             "Tf": [0, 0, 0], "map_Kd": None})
            elif cur is None:
                continue
            elif w[0] in ("Kd", "Ks", "Tf"):
                v = [number(x) for x in w[1:4]]
                cur[w[0]] = v if len(v) == 3 else [v[0]] * 3
            elif w[0] == "illum":
                cur["illum"] = int(number(w[1]))
            elif w[0] == "Ni":
                cur["Ni"] = number(w[1])
            elif w[0] == "map_Kd":
                cur["map_Kd"] = os.path.join(os.path.dirname(path), w[-1])
    return mats


def classify(m):
    """DESIGN §2: a mirror is illum 3, 5 or 8 with max(Ks) > 0; glass illum 4, 6, 7 or 9."""
    if m["illum"] in (3, 5, 8) and max(m["Ks"]) > 0:
        return "mirror"
    if m["illum"] in (4, 6, 7, 9):
        return "glass"
    return "diffuse"


def read_obj(path):
    """Triangles grouped by material: {name: {"pos": [...], "uv": [...], "nrm": [...] or None}}."""
    v, vt, vn = [], [], []
    mats = {}
    groups = {}
    cur = None
    for mtl in mtl_names(path):
        mats.update(read_mtl(mtl))
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            tag = w[0]
            if tag == "v":
                v.append(tuple(number(x) for x in w[1:4]))
            elif tag == "vt":
                vt.append((number(w[1]), number(w[2]) if len(w) > 2 else 0.0))
            elif tag == "vn":
                vn.append(tuple(number(x) for x in w[1:4]))
            elif tag == "usemtl":
                cur = w[1]
            elif tag == "f":
                corners = []
                for c in w[1:]:
                    p = c.split("/")
                    idx = [int(x) if x else 0 for x in p] + [0] * (3 - len(p))

                    def at(i, n):
                        return i - 1 if i > 0 else n + i if i < 0 else None
                    corners.append((at(idx[0], len(v)), at(idx[1], len(vt)), at(idx[2], len(vn))))
                g = groups.setdefault(cur if cur in mats else None, {"pos": [], "uv": [], "nrm": [], "all_vn": True})
                for k in range(1, len(corners) - 1):
                    for c in (corners[0], corners[k], corners[k + 1]):
                        g["pos"].append(v[c[0]])
                        g["uv"].append(vt[c[1]] if c[1] is not None else (0.0, 0.0))
                        if c[2] is None:
                            g["all_vn"] = False
                            g["nrm"].append((0.0, 0.0, 0.0))
                        else:
                            g["nrm"].append(vn[c[2]])
    return groups, mats


# ----------------------------------------------------------------------------------
# the integrator: DESIGN §1's unlit shading
# ----------------------------------------------------------------------------------


def make_integrator(mi, dr):
    class MirageUnlit(mi.SamplingIntegrator):
        """Whitted-style unlit paths of mirrors and glass over Kd x texel surfaces."""

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            self.materials = {}  # shape id -> material record
            self.max_depth = props.get("max_depth", 3)
            self.background = mi.Color3f(0, 0, 0)

        @staticmethod
        def spawn(si, d, g):
            """A ray leaving the hit along d, 10 um off the facet on d's side (g faces the ray
            that arrived). Mitsuba's spawn_ray offsets by (1 + max |p|) x 8.9e-5, which
            shifts a path through a glass sphere by a texel on the wall it reaches."""
            side = g if dr.dot(d, g) > 0 else -g
            return mi.Ray3f(si.p + side * 1e-5, d)

        def albedo(self, m, si):
            kd = mi.Color3f(*m["Kd"])
            if m["texture"] is not None:
                kd = kd * m["texture"].eval(si)
            return kd

        def radiance(self, scene, ray, events):
            si = scene.ray_intersect(ray)
            if not si.is_valid():
                return self.background
            m = self.materials[si.shape.id()]
            if m["kind"] == "diffuse":
                return self.albedo(m, si)
            d = ray.d
            # The facet normal from the triangle's own corners (its winding), turned to the ray.
            ng = m["facet"][si.prim_index]
            entering = dr.dot(d, ng) < 0
            g = ng if entering else -ng
            n = si.sh_frame.n if m["smooth"] else ng
            if dr.dot(n, d) > 0:
                n = -n
            # Where the interpolated normal sends a direction to the wrong side of the facet
            # (only on silhouettes): a mirror reflects by the facet, glass carries nothing,
            # as Mitsuba's own dielectric does.
            consistent = dr.dot(n, g) > 0
            if m["kind"] == "mirror":
                ks = mi.Color3f(*m["Ks"])
                own = (mi.Color3f(1.0) - ks) * self.albedo(m, si)
                if events >= self.max_depth:
                    return own
                r = dr.normalize(d - 2 * dr.dot(d, n) * n)
                if not consistent or dr.dot(r, g) <= 0:
                    r = dr.normalize(d - 2 * dr.dot(d, g) * g)  # a mirror lets nothing through
                return own + ks * self.radiance(scene, self.spawn(si, r, g), events + 1)
            if events >= self.max_depth or not consistent:
                return mi.Color3f(0.0)
            eta = 1.0 / m["Ni"] if entering else m["Ni"]
            cosi = -dr.dot(d, n)
            k = 1.0 - eta * eta * (1.0 - cosi * cosi)
            if k < 0:  # total internal reflection
                out = dr.normalize(d - 2 * dr.dot(d, n) * n)
                if dr.dot(out, g) <= 0:
                    return mi.Color3f(0.0)
                return self.radiance(scene, self.spawn(si, out, g), events + 1)
            out = dr.normalize(eta * d + (eta * cosi - math.sqrt(k)) * n)
            if dr.dot(out, g) >= 0:
                return mi.Color3f(0.0)
            return mi.Color3f(*m["Tf"]) * self.radiance(scene, self.spawn(si, out, g), events + 1)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            return self.radiance(scene, mi.Ray3f(ray), 0), True, []

        def aov_names(self):
            return []

        def to_string(self):
            return "MirageUnlit[max_depth=%d]" % self.max_depth

    return MirageUnlit


def facet_normals(np, pos):
    p = np.asarray(pos, dtype=np.float64).reshape(-1, 3, 3)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ln[ln == 0] = 1
    return n / ln[:, None]


def build_scene(mi, dr, np, level_dir, doc, cam, width, height):
    groups, mats = read_obj(os.path.join(level_dir, doc["mesh"]))
    integrator = mi.load_dict({"type": "mirage_unlit", "max_depth": int(doc.get("render", {}).get("max_depth", 3))})
    integrator.background = mi.Color3f(*doc.get("background", [0, 0, 0]))
    scene = {"type": "scene", "integrator": integrator, "sensor": sensor(mi, cam, width, height)}
    records = []
    for i, (name, g) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
        m = mats.get(name) or {"Kd": [0.8, 0.8, 0.8], "Ks": [0, 0, 0], "illum": 2, "Ni": 0, "Tf": [0, 0, 0],
                               "map_Kd": None}
        nv = len(g["pos"])
        mesh = mi.Mesh("m%d" % i, nv, nv // 3, has_vertex_normals=g["all_vn"], has_vertex_texcoords=True)
        prm = mi.traverse(mesh)
        prm["vertex_positions"] = dr.scalar.ArrayXf(np.asarray(g["pos"], dtype=np.float32).ravel())
        prm["faces"] = dr.scalar.ArrayXu(np.arange(nv, dtype=np.uint32))
        # OBJ's v runs up the image; a bitmap's rows run down it.
        uv = np.asarray(g["uv"], dtype=np.float32)
        uv[:, 1] = 1.0 - uv[:, 1]
        prm["vertex_texcoords"] = dr.scalar.ArrayXf(uv.ravel())
        if g["all_vn"]:
            prm["vertex_normals"] = dr.scalar.ArrayXf(np.asarray(g["nrm"], dtype=np.float32).ravel())
        prm.update()
        tex = None
        if m["map_Kd"]:
            tex = mi.load_dict({"type": "bitmap", "filename": m["map_Kd"], "raw": True,
                                "filter_type": "bilinear", "wrap_mode": "repeat"})
        kind = classify(m)
        tf = m["Tf"] if max(m["Tf"]) > 0 else [1.0, 1.0, 1.0]
        records.append((mesh, {"kind": kind, "Kd": m["Kd"], "Ks": m["Ks"], "Tf": tf,
                               "Ni": m["Ni"] if m["Ni"] > 1 else 1.5, "texture": tex, "smooth": g["all_vn"],
                               "facet": [mi.Vector3f(*n) for n in facet_normals(np, g["pos"])]}))
        scene["m%d" % i] = mesh
    sc = mi.load_dict(scene)
    for mesh, rec in records:
        integrator.materials[mesh.id()] = rec
    return sc, integrator


def camera_of(doc, name):
    c = doc["cameras"][name]
    if "path" in c:
        p = c["path"][0]
        return {"eye": p["eye"], "at": p["at"], "up": p.get("up", c.get("up", [0, 1, 0])), "fov": c.get("fov", 60)}
    return {"eye": c["eye"], "at": c["at"], "up": c.get("up", [0, 1, 0]), "fov": c.get("fov", 60)}


def sensor(mi, cam, width, height):
    """gluLookAt + gluPerspective (vertical fov, near 0.01) as Mitsuba's perspective camera."""
    return {
        "type": "perspective", "fov": cam["fov"], "fov_axis": "y", "near_clip": 0.01, "far_clip": 1e5,
        "to_world": mi.ScalarTransform4f().look_at(origin=cam["eye"], target=cam["at"], up=cam["up"]),
        "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                 "pixel_format": "rgb", "component_format": "float32"},
        "sampler": {"type": "stratified", "sample_count": SPP_SIDE * SPP_SIDE, "jitter": False},
    }


# ----------------------------------------------------------------------------------
# 16-bit PNG
# ----------------------------------------------------------------------------------


def write_png16(np, path, img):
    """img: float (h, w, 3) linear values in [0, 1] -> 16-bit RGB PNG, every row Up-filtered."""
    h, w, _ = img.shape
    v = np.clip(np.rint(np.nan_to_num(img, nan=0.0) * 65535.0), 0, 65535).astype(">u2")
    rows = v.reshape(h, w * 3).view(np.uint8).reshape(h, w * 6)
    up = rows.copy()
    up[1:] = (rows[1:].astype(np.int16) - rows[:-1].astype(np.int16)).astype(np.uint8)
    raw = np.concatenate([np.full((h, 1), 2, np.uint8), up], axis=1)
    raw[0, 0] = 0  # the first row has nothing above it: filter None

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)) +
           chunk(b"IDAT", zlib.compress(raw.tobytes(), 9)) + chunk(b"IEND", b""))
    with open(path, "wb") as f:
        f.write(png)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", default=",".join(LEVELS))
    ap.add_argument("--cameras", default="", help="only these cameras (comma-separated)")
    ap.add_argument("--size", default="480x270")
    ap.add_argument("--out", default=os.path.join(SRC, "tests", "data", "mitsuba"))
    a = ap.parse_args(argv)
    import numpy as np
    import mitsuba as mi
    import drjit as dr
    mi.set_variant("scalar_rgb")
    width, height = (int(x) for x in a.size.split("x"))
    mi.register_integrator("mirage_unlit", make_integrator(mi, dr))
    man_path = os.path.join(a.out, "manifest.json")
    manifest = {"levels": {}}
    if os.path.exists(man_path):
        with open(man_path) as f:
            manifest = json.load(f)
    manifest.update({"size": a.size, "samples_per_pixel": SPP_SIDE * SPP_SIDE, "mitsuba": mi.__version__,
                     "variant": "scalar_rgb", "tool": "tools/mitsuba_truth.py"})
    only = set(c for c in a.cameras.split(",") if c)
    for lvl in a.levels.split(","):
        level_dir = os.path.join(SRC, "levels", lvl)
        with open(os.path.join(level_dir, lvl + ".json")) as f:
            doc = json.load(f)
        os.makedirs(os.path.join(a.out, lvl), exist_ok=True)
        entry = manifest["levels"].get(lvl, {})
        h = level_hash(level_dir)
        if entry.get("hash") != h:
            entry = {"hash": h, "cameras": {}}
        for cam in sorted(doc.get("cameras", {})):
            if only and cam not in only:
                continue
            t0 = time.time()
            scene, _ = build_scene(mi, dr, np, level_dir, doc, camera_of(doc, cam), width, height)
            img = np.array(mi.render(scene, spp=SPP_SIDE * SPP_SIDE), dtype=np.float32)
            out = os.path.join(a.out, lvl, cam + ".png")
            write_png16(np, out, img)
            entry["cameras"][cam] = os.path.relpath(out, a.out)
            print("%s %s: %.0f s -> %s" % (lvl, cam, time.time() - t0, out), flush=True)
        manifest["levels"][lvl] = entry
        with open(man_path, "w") as f:
            json.dump(manifest, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
