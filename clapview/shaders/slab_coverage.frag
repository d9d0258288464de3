#version 330 core
// A rounded box's fragment with analytic edge coverage. The box is its core box swept by
// the corner radius, so on screen it is the projected core box grown by the projected
// radius: where the view ray passes through the core box the pixel is inside by at least
// that radius; elsewhere the outline is the nearest of the edges that outline the core box
// (at most six of the twelve), swept as capsules.

#include "coverage.glsl"


flat in vec3 v_centre;
flat in mat3 v_axes;
flat in vec3 v_core;
flat in vec3 v_corners_px[8];
flat in int v_outline_edges;  // bit 3i + k: the edge from corner i along axis k

bool ray_meets_core() {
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
    return enter <= leave && leave > 0.0;
}

void main() {
    if (ray_meets_core()) {
        shade(DEEP_INSIDE_PX, normalize(v_normal));
        return;
    }
    vec2 pixel = pixel_in_viewport();
    float nearest = DEEP_INSIDE_PX;
    int from = 0;
    int to = 1;
    for (int i = 0; i < 8; ++i) {
        for (int k = 0; k < 3; ++k) {
            int j = i | (1 << k);
            if ((v_outline_edges & (1 << (3 * i + k))) != 0) {
                // the search takes each edge for a capsule of its mean radius (no
                // branches: cheap for a SIMD rasterizer); the nearest is then exact
                vec2 a = v_corners_px[i].xy;
                vec2 ab = v_corners_px[j].xy - a;
                vec2 ap = pixel - a;
                float h = clamp(dot(ap, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
                float distance = length(ap - h * ab)
                                 - mix(v_corners_px[i].z, v_corners_px[j].z, h);
                if (distance < nearest) {
                    nearest = distance;
                    from = i;
                    to = j;
                }
            }
        }
    }
    Outline outline = capsule_outline(pixel, v_corners_px[from], v_corners_px[to]);
    shade(-outline.distance, outline_normal(outline, -outline.distance));
}
