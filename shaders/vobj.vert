#version 450
// A virtual object: each vertex is a screen position and a path length
// along that pixel's eye ray (the request's), drawn with the node's view;
// its receiver's real position, normal, uv and material are fetched from
// the scene's triangles and posed, so that it is shaded where it really is.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(location = 0) in uint in_xy;          // 1/SH_VOB_SUBPIXEL pixel from the window's corner, x low
layout(location = 1) in float in_length;
layout(location = 2) in uint in_tri;         // 0xffffffff: the sky
layout(location = 3) in vec2 in_bary;        // unorm16
layout(location = 4) in vec2 in_to_viewer;   // octahedral, snorm16
layout(location = 5) in vec4 in_weight;      // rgb 10:10:10 unorm
layout(location = 6) in uint in_add;         // E5B9G9R9
layout(location = 7) in uint in_lights;

layout(set = 0, binding = 0, std430) readonly buffer Passes { sh_pass passes[]; };
layout(set = 0, binding = 1, std430) readonly buffer Instances { mat4 models[]; };
layout(set = 0, binding = 5, std430) readonly buffer Receivers { sh_receiver_vertex rverts[]; };
layout(set = 0, binding = 6, std430) readonly buffer ReceiverTris { uvec4 rtris[]; };

layout(push_constant) uniform Draw { sh_vobj_draw d; } draw;

layout(location = 0) out vec3 v_rpos;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_uv;
layout(location = 3) flat out uint v_material;
layout(location = 4) out vec3 v_to_viewer;
layout(location = 5) out vec3 v_weight;
layout(location = 6) out vec3 v_add;
layout(location = 7) flat out uvec2 v_lights;

vec3 oct_decode(vec2 e)
{
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * vec2(n.x >= 0.0 ? 1.0 : -1.0, n.y >= 0.0 ? 1.0 : -1.0);
    return normalize(n);
}

void main()
{
    // The virtual position, as the tracer placed it: eye + dir * length.
    vec2 px = draw.d.window.xy + vec2(in_xy & 0xffffu, in_xy >> 16) / float(SH_VOB_SUBPIXEL);
    vec4 pn = draw.d.inv_viewproj * vec4(2.0 * px / draw.d.window.zw - 1.0, 1.0, 1.0);
    vec3 eye = draw.d.eye.xyz;
    vec3 vpos = eye + normalize(pn.xyz / pn.w - eye) * in_length;
    gl_Position = passes[draw.d.draw.x].viewproj * vec4(vpos, 1.0);
    if (in_tri == 0xffffffffu) {
        v_rpos = vec3(0.0);
        v_normal = vec3(0.0, 0.0, 1.0);
        v_uv = vec2(0.0);
        v_material = draw.d.draw.w;
    } else {
        uvec4 t = rtris[in_tri];
        vec3 b = vec3(1.0 - in_bary.x - in_bary.y, in_bary);
        sh_receiver_vertex a = rverts[t.x], c = rverts[t.y], e = rverts[t.z];
        vec4 p = b.x * a.pos_u + b.y * c.pos_u + b.z * e.pos_u;
        vec4 n = b.x * a.normal_v + b.y * c.normal_v + b.z * e.normal_v;
        mat4 model = models[t.w >> 16];
        v_rpos = (model * vec4(p.xyz, 1.0)).xyz;
        v_normal = mat3(model) * n.xyz;
        v_uv = vec2(p.w, n.w);
        v_material = t.w & 0xffffu;
    }
    v_to_viewer = oct_decode(in_to_viewer);
    v_weight = in_weight.rgb;
    v_add = vec3(in_add & 511u, (in_add >> 9) & 511u, (in_add >> 18) & 511u) * exp2(float(int(in_add >> 27) - 24));
    v_lights = uvec2(in_lights, 0xffffffffu);
}
