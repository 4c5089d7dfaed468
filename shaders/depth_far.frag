#version 450
// Clears depth inside a freshly marked portal window: the farthest depth
// (0 with Mirage's reversed depth), no colour. Declares scene.vert's outputs
// so the interface matches.
layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;
layout(location = 3) flat in uint v_material;
void main() { gl_FragDepth = 0.0; }
