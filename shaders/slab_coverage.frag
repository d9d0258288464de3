#version 330 core
// A rounded box's fragment with analytic edge coverage (drawn by slab_band.vert). The box
// is its core box swept by the corner radius, so on screen it is the projected core box
// grown by the projected radius: where the view ray passes through the core box the pixel
// is inside by at least that radius, and the surface it sees is the flat face the ray
// enters; elsewhere the outline is the nearest of the silhouette loop's sides, swept as
// capsules.

#include "coverage.glsl"

flat in vec3 v_centre;
flat in mat3 v_axes;
flat in vec3 v_core;
flat in vec3 v_loop_px[6];  // counter-clockwise: x, y, corner radius

void main() {
    mat3 to_local = transpose(v_axes);
    vec3 origin = to_local * (eye - v_centre);
    vec3 direction = to_local * (v_position - eye);
    vec3 inverse = 1.0 / direction;  // infinities where the ray runs along a face
    vec3 t0 = (-v_core - origin) * inverse;
    vec3 t1 = (v_core - origin) * inverse;
    vec3 near = min(t0, t1);
    vec3 far = max(t0, t1);
    float enter = max(max(near.x, near.y), near.z);
    float leave = min(min(far.x, far.y), far.z);
    if (enter <= leave && leave > 0.0) {
        vec3 face = vec3(equal(near, vec3(enter))) * -sign(direction);
        shade(DEEP_INSIDE_PX, normalize(v_axes * face));
        return;
    }
    vec2 pixel = pixel_in_viewport();
    float nearest = DEEP_INSIDE_PX;
    vec3 from = v_loop_px[0];
    vec3 to = v_loop_px[1];
    for (int i = 0; i < 6; ++i) {
        // the search takes each side for a capsule of its mean radius (no branches:
        // cheap for a SIMD rasterizer); the nearest is then exact
        vec2 a = v_loop_px[i].xy;
        vec2 ab = v_loop_px[(i + 1) % 6].xy - a;
        vec2 ap = pixel - a;
        float h = clamp(dot(ap, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
        float distance = length(ap - h * ab) - mix(v_loop_px[i].z, v_loop_px[(i + 1) % 6].z, h);
        if (distance < nearest) {
            nearest = distance;
            from = v_loop_px[i];
            to = v_loop_px[(i + 1) % 6];
        }
    }
    Outline outline = capsule_outline(pixel, from, to);
    shade(-outline.distance, outline_normal(outline, -outline.distance));
}
