// The shading model (DESIGN §1), shared by scene.frag and vobj.frag and
// mirrored line for line by engine/trace/trc.c (trc_shade).
//
// The light loop is unrolled (LIGHTS is the level's light count) and
// branch-free: llvmpipe runs every lane through both sides of a divergent
// branch, so skipping lights per fragment costs more than it saves. The
// highlight loop runs only for materials that have one.
#ifndef MIRAGE_SHADE_GLSL
#define MIRAGE_SHADE_GLSL

layout(constant_id = 0) const uint UNLIT = 0;
layout(constant_id = 1) const uint LIGHTS = 0;

layout(set = 0, binding = 2, std430) readonly buffer Materials { sh_material materials[]; };
layout(set = 0, binding = 3, std140) uniform Frame { sh_frame frame; };
layout(set = 0, binding = 4) uniform sampler2DArray textures;

vec3 mirage_albedo(sh_material m, vec2 uv)
{
    vec3 kd = m.kd.rgb;
    if (m.kd.w >= 0.0) kd *= texture(textures, vec3(uv, m.kd.w)).rgb;
    return kd;
}

// Whether light i reaches the surface: bit i of the mask its polygon or
// virtual vertex carries (the paper's lit/shadow classification, engine/shadow).
float mirage_reaches(uvec2 lights, uint i)
{
    if (frame.counts.y == 0u) return 1.0;
    return float(bitfieldExtract(lights[i >> 5u], int(i & 31u), 1));
}

// The colour a surface shows by itself towards V (unit, from the surface);
// lights not in the mask leave it ambient only, as in their shadow.
vec3 mirage_shade(sh_material m, vec3 kd, vec3 P, vec3 normal, vec3 V, uvec2 lights)
{
    if (UNLIT != 0) return kd;
    uint kind = uint(m.ke.w);
    vec3 N = normalize(normal);
    if (dot(N, V) < 0.0) N = -N;
    // Mirrors and glass reflect through their portal, not as highlights.
    bool highlight = kind == SH_KIND_DIFFUSE && max(m.ks.r, max(m.ks.g, m.ks.b)) > 0.0;
    vec3 diffuse = vec3(0.0), specular = vec3(0.0);
    for (uint i = 0; i < LIGHTS; i++) {
        vec3 Lv = frame.lights[i].position.xyz - P;
        float inv = inversesqrt(max(dot(Lv, Lv), 1e-8));
        float ndl = max(dot(N, Lv) * inv, 0.0);
        diffuse += frame.lights[i].radiance.rgb * (ndl * inv * inv * mirage_reaches(lights, i));
    }
    if (highlight) {
        for (uint i = 0; i < LIGHTS; i++) {
            vec3 Lv = frame.lights[i].position.xyz - P;
            float inv = inversesqrt(max(dot(Lv, Lv), 1e-8));
            vec3 L = Lv * inv;
            float ndl = dot(N, L);
            vec3 H = normalize(L + V);
            float sp = ndl > 0.0 ? pow(max(dot(N, H), 0.0), m.ks.w) : 0.0;
            specular += frame.lights[i].radiance.rgb * (sp * inv * inv * mirage_reaches(lights, i));
        }
    }
    return frame.ambient.rgb * kd + m.ke.rgb + kd * diffuse + m.ks.rgb * specular * float(highlight);
}

#endif
