#version 450
// Blinn-Phong from point lights (intensity / d^2), ambient, textures and
// emission (lit), or Kd x texel exactly (unlit). Two-sided: the normal faces
// the viewer of this portal level.
//
// The light loop is unrolled (LIGHTS is the level's light count) and
// branch-free: llvmpipe runs every lane through both sides of a divergent
// branch, so skipping lights per fragment costs more than it saves. The
// highlight loop runs only for materials that have one.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(constant_id = 0) const uint UNLIT = 0;
layout(constant_id = 1) const uint LIGHTS = 0; // the level's light count: the loop unrolls

layout(set = 0, binding = 0, std430) readonly buffer Passes { sh_pass passes[]; };
layout(set = 0, binding = 2, std430) readonly buffer Materials { sh_material materials[]; };
layout(set = 0, binding = 3, std140) uniform Frame { sh_frame frame; };
layout(set = 0, binding = 4) uniform sampler2DArray textures;

layout(push_constant) uniform Draw { uint pass; uint instance; uint mode; uint pad; } draw;

layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;
layout(location = 3) flat in uint v_material;

layout(location = 0) out vec4 out_color;

void main()
{
    sh_material m = materials[v_material];
    vec3 kd = m.kd.rgb;
    if (m.kd.w >= 0.0) kd *= texture(textures, vec3(v_uv, m.kd.w)).rgb;
    uint kind = uint(m.ke.w);
    vec3 color;
    if (UNLIT != 0) {
        color = kd;
    } else {
        vec3 eye = passes[draw.pass].eye.xyz;
        vec3 V = normalize(eye - v_world);
        vec3 N = normalize(v_normal);
        if (dot(N, V) < 0.0) N = -N;
        // Mirrors and glass reflect through their portal, not as highlights.
        bool highlight = kind == SH_KIND_DIFFUSE && max(m.ks.r, max(m.ks.g, m.ks.b)) > 0.0;
        vec3 diffuse = vec3(0.0), specular = vec3(0.0);
        for (uint i = 0; i < LIGHTS; i++) {
            vec3 Lv = frame.lights[i].position.xyz - v_world;
            float inv = inversesqrt(max(dot(Lv, Lv), 1e-8));
            float ndl = max(dot(N, Lv) * inv, 0.0);
            diffuse += frame.lights[i].radiance.rgb * (ndl * inv * inv);
        }
        if (highlight) {
            for (uint i = 0; i < LIGHTS; i++) {
                vec3 Lv = frame.lights[i].position.xyz - v_world;
                float inv = inversesqrt(max(dot(Lv, Lv), 1e-8));
                vec3 L = Lv * inv;
                float ndl = dot(N, L);
                vec3 H = normalize(L + V);
                float sp = ndl > 0.0 ? pow(max(dot(N, H), 0.0), m.ks.w) : 0.0;
                specular += frame.lights[i].radiance.rgb * (sp * inv * inv);
            }
        }
        color = frame.ambient.rgb * kd + m.ke.rgb + kd * diffuse + m.ks.rgb * specular * float(highlight);
    }
    if (draw.mode == SH_MODE_PORTAL_OWN) {
        // Mirrors keep (1 - Ks) of their own colour; glass keeps none.
        color *= kind == SH_KIND_MIRROR ? (vec3(1.0) - m.ks.rgb) : vec3(0.0);
    }
    out_color = vec4(color, 1.0);
}
