#version 450
// Every world triangle at any portal level: the shading model of
// shared/shade.glsl, seen from this level's eye.
#extension GL_GOOGLE_include_directive : require
#include "shared/mirage_shared.h"

layout(set = 0, binding = 0, std430) readonly buffer Passes { sh_pass passes[]; };
#include "shared/shade.glsl"

layout(push_constant) uniform Draw { uint pass; uint instance; uint mode; uint pad; } draw;

layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;
layout(location = 3) flat in uint v_material;
layout(location = 4) flat in uvec2 v_lights;

layout(location = 0) out vec4 out_color;

void main()
{
    sh_material m = materials[v_material];
    vec3 V = normalize(passes[draw.pass].eye.xyz - v_world);
    vec3 color = mirage_shade(m, mirage_albedo(m, v_uv), v_world, v_normal, V, v_lights);
    if (draw.mode == SH_MODE_PORTAL_OWN) {
        // Mirrors keep (1 - Ks) of their own colour; glass keeps none.
        color *= uint(m.ke.w) == SH_KIND_MIRROR ? (vec3(1.0) - m.ks.rgb) : vec3(0.0);
    }
    out_color = vec4(color, 1.0);
}
