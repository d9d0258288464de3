#version 330 core
// A tapered capsule's fragment for analytic coverage, shaded from its outline on screen (the
// outline of the two projected end discs and their tangents): a sphere or cylinder of the
// outline's radius, so the shading is the exact surface's wherever the mesh's facets fall,
// and the two passes meet without a seam. With EDGE defined (the edge pass) the pixel's
// coverage is its share inside the outline; without (the opaque pass) it is covered fully.

#include "coverage.glsl"

flat in vec3 v_start_px;
flat in vec3 v_end_px;
flat in vec4 v_taper;
flat in float v_reach;

void main() {
    Outline outline = tapered_outline(pixel_in_viewport(), v_start_px, v_end_px, v_taper, v_reach);
#ifdef EDGE
    shade(-outline.distance, outline_normal(outline, -outline.distance));
#else
    shade(DEEP_INSIDE_PX, outline_normal(outline, -outline.distance));
#endif
}
