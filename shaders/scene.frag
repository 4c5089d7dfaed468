#version 450
// Blinn-Phong from point lights (intensity / d^2), ambient, textures and
// emission (lit), or Kd x texel exactly (unlit). Two-sided: the normal faces
// the viewer of this portal level.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(constant_id = 0) const uint UNLIT = 0;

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
        color = frame.ambient.rgb * kd + m.ke.rgb;
        uint n = frame.counts.x;
        for (uint i = 0; i < n; i++) {
            vec3 Lv = frame.lights[i].position.xyz - v_world;
            float d2 = max(dot(Lv, Lv), 1e-8);
            vec3 L = Lv * inversesqrt(d2);
            float ndl = dot(N, L);
            if (ndl <= 0.0) continue;
            vec3 radiance = frame.lights[i].radiance.rgb / d2;
            vec3 c = kd * ndl;
            // Mirrors and glass reflect through their portal, not as highlights.
            if (kind == SH_KIND_DIFFUSE) {
                vec3 H = normalize(L + V);
                c += m.ks.rgb * pow(max(dot(N, H), 0.0), m.ks.w);
            }
            color += c * radiance;
        }
    }
    if (draw.mode == SH_MODE_PORTAL_OWN) {
        // Mirrors keep (1 - Ks) of their own colour; glass keeps none.
        color *= kind == SH_KIND_MIRROR ? (vec3(1.0) - m.ks.rgb) : vec3(0.0);
    }
    out_color = vec4(color, 1.0);
}
