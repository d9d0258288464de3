#version 330 core
// A tapered capsule's edge band for analytic coverage: a ring on screen around the
// capsule's outline (its two projected end discs and their outer tangents), from
// `band_inner_px` inside it to `band_outer_px` outside, built from the projected discs
// alone. Only those pixels can need an edge fragment (the opaque pass covers the rest),
// so the edge shader's rasterizer never walks the capsule's inside.
//
// The template runs around the outline: the end disc's arc, the outer tangent to the start
// disc, the start disc's arc and the other tangent back. Each vertex takes the depth of its
// end sphere's point under it (the silhouette's, on and outside the outline), pushed
// `depth_push_px` pixels' worth farther from the eye, as the surface pass's edges did.

#include "grown_surface.glsl"
#include "capsule_taper.glsl"
#include "turned_normal.glsl"

in vec4 template_band;  // x: 0 the start disc's arc, 1 the end disc's; y: the fraction along
                        // it; z: 0 the inner side, 1 the outer; w: the arc's steps
#include "capsule_instance.glsl"


flat out vec3 v_colour;
out vec3 v_position;       // the capsule's surface point here, right-handed frame
flat out vec3 v_start_px;  // x, y, radius, in pixels from the viewport's corner
flat out vec3 v_end_px;
flat out vec4 v_taper;    // capsule_taper of the two
flat out float v_reach;

const float PI = 3.14159265358979;

void main() {
    vec3 a = disc_pixels(start_radius.xyz, start_radius.w);
    vec3 b = disc_pixels(end_radius.xyz, end_radius.w);
    capsule_taper(a, b, v_taper, v_reach);
    vec2 u = v_taper.xy;
    vec2 side = vec2(-u.y, u.x);
    // the outline's normal at angle t from u belongs to the end disc where cos t > sin of
    // the taper: |t| < its acos (no arc at all where one disc holds the other)
    float sin_taper = v_reach < 0.0 ? sign(a.z - b.z) : v_taper.z;
    float end_half = acos(sin_taper);
    bool on_end = template_band.x > 0.5;
    float span = on_end ? 2.0 * end_half : 2.0 * (PI - end_half);
    float angle = (on_end ? -end_half : end_half) + span * template_band.y;
    vec2 normal_px = cos(angle) * u + sin(angle) * side;
    vec3 disc = on_end ? b : a;
    // the outer side's chords must stay outside its circle: its vertices lie farther out
    float half_step = 0.5 * span / template_band.w;
    float reach = template_band.z > 0.5 ? (disc.z + band_outer_px) / cos(min(half_step, 1.2))
                                        : max(disc.z - band_inner_px, 0.0);
    vec2 pixel = disc.xy + reach * normal_px;

    // the sphere's point under the vertex (on the outline and outside it: the silhouette)
    vec3 centre = on_end ? end_radius.xyz : start_radius.xyz;
    float radius = on_end ? end_radius.w : start_radius.w;
    float across = clamp(reach / max(disc.z, 1e-3), 0.0, 1.0);
    vec3 surface = centre + radius * turned_normal(normal_px, normalize(eye - centre), across);
    vec4 clip = view_projection * vec4(surface, 1.0);

    v_colour = colour;
    v_position = surface;
    v_start_px = a;
    v_end_px = b;
    gl_Position = vec4((pixel / viewport_size * 2.0 - 1.0) * clip.w,
                       pushed_depth(surface, clip) * clip.w, clip.w);
}
