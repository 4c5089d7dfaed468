/* obj_shim: tinyobj::ObjReader -> malloc'd C arrays. The only C++ in Mirage.
 *
 * Libtinyobjloader (Debian, float real_t) holds the implementation, so
 * TINYOBJLOADER_IMPLEMENTATION is NOT defined here. Every exception stops at
 * the C boundary. What tinyobjloader lets through silently (bad numbers,
 * out-of-range indices) has been rejected by lvl_obj.c before we get here.
 */
#include "obj_shim.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include <tiny_obj_loader.h>

namespace {

// malloc that throws, so one catch frees everything on the way out.
template <class T> T *alloc_array(size_t n)
{
    if (n > SIZE_MAX / sizeof(T)) throw std::bad_alloc();
    void *p = std::malloc(n ? n * sizeof(T) : 1);
    if (!p) throw std::bad_alloc();
    return static_cast<T *>(p);
}

char *dup_string(const std::string &s)
{
    char *p = alloc_array<char>(s.size() + 1);
    std::memcpy(p, s.data(), s.size());
    p[s.size()] = '\0';
    return p;
}

std::string trimmed(const std::string &s)
{
    const char *ws = " \t\r\n";
    size_t b = s.find_first_not_of(ws);
    if (b == std::string::npos) return std::string();
    size_t e = s.find_last_not_of(ws);
    return s.substr(b, e - b + 1);
}

uint32_t count32(size_t n)
{
    if (n > UINT32_MAX) throw std::length_error("more than 2^32 elements");
    return static_cast<uint32_t>(n);
}

void copy3(float *dst, const tinyobj::real_t *src)
{
    for (int i = 0; i < 3; i++) dst[i] = static_cast<float>(src[i]);
}

void fill(const tinyobj::ObjReader &reader, obj_shim_mesh *out)
{
    const tinyobj::attrib_t &a = reader.GetAttrib();
    const std::vector<tinyobj::shape_t> &shapes = reader.GetShapes();
    const std::vector<tinyobj::material_t> &mats = reader.GetMaterials();

    out->position_count = count32(a.vertices.size() / 3);
    out->positions = alloc_array<float>(size_t(out->position_count) * 3);
    for (size_t i = 0; i < size_t(out->position_count) * 3; i++) out->positions[i] = a.vertices[i];
    out->normal_count = count32(a.normals.size() / 3);
    out->normals = alloc_array<float>(size_t(out->normal_count) * 3);
    for (size_t i = 0; i < size_t(out->normal_count) * 3; i++) out->normals[i] = a.normals[i];
    out->texcoord_count = count32(a.texcoords.size() / 2);
    out->texcoords = alloc_array<float>(size_t(out->texcoord_count) * 2);
    for (size_t i = 0; i < size_t(out->texcoord_count) * 2; i++) out->texcoords[i] = a.texcoords[i];

    // Triangulation leaves 3 corners per face; fan anything else defensively.
    size_t tris = 0;
    for (const tinyobj::shape_t &sh : shapes)
        for (unsigned char n : sh.mesh.num_face_vertices)
            if (n >= 3) tris += size_t(n) - 2;
    out->tri_count = count32(tris);
    out->corners = alloc_array<int32_t>(tris * 9);
    out->tri_material = alloc_array<int32_t>(tris);
    out->tri_shape = alloc_array<uint32_t>(tris);
    out->shape_count = count32(shapes.size());
    out->shape_names = alloc_array<char *>(shapes.size());
    for (size_t s = 0; s < shapes.size(); s++) out->shape_names[s] = nullptr;

    size_t t = 0;
    for (size_t s = 0; s < shapes.size(); s++) {
        const tinyobj::mesh_t &m = shapes[s].mesh;
        out->shape_names[s] = dup_string(trimmed(shapes[s].name));
        size_t first = 0;
        for (size_t f = 0; f < m.num_face_vertices.size(); f++) {
            size_t n = m.num_face_vertices[f];
            if (first + n > m.indices.size()) throw std::length_error("face indices out of bounds");
            for (size_t k = 1; n >= 3 && k + 1 < n; k++) {
                const tinyobj::index_t *ix[3] = { &m.indices[first], &m.indices[first + k],
                                                  &m.indices[first + k + 1] };
                for (int c = 0; c < 3; c++) {
                    int32_t *dst = &out->corners[(t * 3 + size_t(c)) * 3];
                    dst[0] = ix[c]->vertex_index;
                    dst[1] = ix[c]->texcoord_index;
                    dst[2] = ix[c]->normal_index;
                }
                int mat = f < m.material_ids.size() ? m.material_ids[f] : -1;
                out->tri_material[t] = (mat >= 0 && size_t(mat) < mats.size()) ? mat : -1;
                out->tri_shape[t] = static_cast<uint32_t>(s);
                t++;
            }
            first += n;
        }
    }

    out->material_count = count32(mats.size());
    out->materials = alloc_array<obj_shim_material>(mats.size());
    std::memset(out->materials, 0, mats.size() * sizeof *out->materials);
    for (size_t i = 0; i < mats.size(); i++) {
        const tinyobj::material_t &src = mats[i];
        obj_shim_material *dst = &out->materials[i];
        dst->name = dup_string(src.name);
        dst->illum = src.illum;
        copy3(dst->kd, src.diffuse);
        copy3(dst->ks, src.specular);
        copy3(dst->ke, src.emission);
        copy3(dst->tf, src.transmittance);
        dst->ns = static_cast<float>(src.shininess);
        dst->ni = static_cast<float>(src.ior);
        dst->map_kd = src.diffuse_texname.empty() ? nullptr : dup_string(src.diffuse_texname);
    }
    out->warnings = dup_string(reader.Warning());
}

void set_err(char *err, size_t err_size, const char *what)
{
    if (err && err_size) std::snprintf(err, err_size, "%s", what);
}

} // namespace

extern "C" int obj_shim_parse(const char *obj_text, size_t obj_len, const char *mtl_text,
                              size_t mtl_len, obj_shim_mesh *out, char *err, size_t err_size)
{
    std::memset(out, 0, sizeof *out);
    try {
        tinyobj::ObjReaderConfig config;
        config.triangulate = true;
        config.vertex_color = false;
        tinyobj::ObjReader reader;
        std::string obj(obj_text, obj_len);
        std::string mtl(mtl_text ? mtl_text : "", mtl_text ? mtl_len : 0);
        if (!reader.ParseFromString(obj, mtl, config)) {
            std::string e = trimmed(reader.Error());
            set_err(err, err_size, e.empty() ? "tinyobjloader failed" : e.c_str());
            return OBJ_SHIM_EPARSE;
        }
        fill(reader, out);
        return OBJ_SHIM_OK;
    } catch (const std::bad_alloc &) {
        obj_shim_free(out);
        set_err(err, err_size, "out of memory in tinyobjloader");
        return OBJ_SHIM_ENOMEM;
    } catch (const std::exception &e) {
        obj_shim_free(out);
        set_err(err, err_size, e.what());
        return OBJ_SHIM_EPARSE;
    } catch (...) {
        obj_shim_free(out);
        set_err(err, err_size, "unknown C++ exception in tinyobjloader");
        return OBJ_SHIM_EPARSE;
    }
}

extern "C" void obj_shim_free(obj_shim_mesh *m)
{
    if (!m) return;
    std::free(m->positions);
    std::free(m->normals);
    std::free(m->texcoords);
    std::free(m->corners);
    std::free(m->tri_material);
    std::free(m->tri_shape);
    if (m->shape_names)
        for (uint32_t i = 0; i < m->shape_count; i++) std::free(m->shape_names[i]);
    std::free(m->shape_names);
    if (m->materials) {
        for (uint32_t i = 0; i < m->material_count; i++) {
            std::free(m->materials[i].name);
            std::free(m->materials[i].map_kd);
        }
    }
    std::free(m->materials);
    std::free(m->warnings);
    std::memset(m, 0, sizeof *m);
}
