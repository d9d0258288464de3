#version 330 core
// A rounded box's edge band for analytic coverage: a ring on screen around its outline,
// from `band_inner_px` inside it to `band_outer_px` outside, so that the edge shader's
// rasterizer never walks the box's inside (the opaque pass covers it).
//
// The box is its core box swept by the corner radius. On screen the core box is a convex
// polygon whose sides are the core edges between a face turned to the eye and one turned
// away (the silhouette loop: six corners, or four seen square on, each of those twice), and
// the outline is that polygon grown by each corner's projected radius. The ring takes the
// loop's largest radius outside and its smallest inside, so that it holds the outline
// whatever the radii between; where the smallest radius is under `band_inner_px` (a thin
// box) the ring's inside closes at the loop's centre. Each vertex takes the depth of the
// rounded surface at its corner, pushed `depth_push_px` pixels' worth farther from the eye.

#include "grown_surface.glsl"
#include "turned_normal.glsl"

in vec4 template_band;  // x: the loop's corner (0-5), y: the fraction along its arc,
                        // z: 0 the inner side, 1 the outer; w: the arc's steps
#include "slab_instance.glsl"


flat out vec3 v_colour;
out vec3 v_position;          // the box's surface depth on this pixel's view ray
flat out vec3 v_centre;
flat out mat3 v_axes;
flat out vec3 v_core;         // the core box's half extents
flat out vec3 v_loop_px[6];   // the silhouette loop counter-clockwise: x, y, corner radius

// The silhouette loop's corners as signs along the box's axes, from where the eye lies
// against the core box's face planes (+1 or -1 beyond a face, 0 between the two).
vec3 loop_corner(int slot, vec3 towards) {
    int turned = int(dot(abs(towards), vec3(1.0)));  // faces turned to the eye
    vec3 signs = vec3(towards.x == 0.0 ? 1.0 : towards.x, towards.y == 0.0 ? 1.0 : towards.y,
                      towards.z == 0.0 ? 1.0 : towards.z);
    ivec3 flip = ivec3(0);  // which of the signs the slot's corner has the other way
    if (turned == 3) {  // a corner faces the eye: the six corners around it
        const int flips[6] = int[6](1, 3, 2, 6, 4, 5);  // bit k flips axis k
        int f = flips[slot];
        flip = ivec3(f & 1, (f >> 1) & 1, (f >> 2) & 1);
    } else {
        // one axis (turned == 2) or two (turned < 2) have the eye between their faces;
        // `a` is the axis of a face turned to the eye
        int a = towards.x != 0.0 ? 0 : (towards.y != 0.0 ? 1 : 2);
        if (turned == 2) {  // two faces turned, along a and b (k between): their six corners
            int k = towards.x == 0.0 ? 0 : (towards.y == 0.0 ? 1 : 2);
            int b = 3 - a - k;
            const int use_b[6] = int[6](0, 1, 1, 0, 0, 0);
            const int use_k[6] = int[6](0, 0, 1, 1, 1, 0);
            const int use_a[6] = int[6](0, 0, 0, 0, 1, 1);
            flip[a] = use_a[slot];
            flip[b] = use_b[slot];
            flip[k] = use_k[slot];
        } else {  // one face turned (seen square on): its four corners, two of them twice
            int b = (a + 1) % 3;
            int c = (a + 2) % 3;
            const int use_b[6] = int[6](0, 1, 1, 1, 0, 0);
            const int use_c[6] = int[6](0, 0, 0, 1, 1, 1);
            flip[b] = use_b[slot];
            flip[c] = use_c[slot];
        }
    }
    return signs * (1.0 - 2.0 * vec3(flip));
}

vec2 outward_normal(vec2 from, vec2 to) {  // of a side of a counter-clockwise polygon
    vec2 along = to - from;
    float length_px = length(along);
    return length_px > 1e-4 ? vec2(along.y, -along.x) / length_px : vec2(0.0);
}

void main() {
    mat3 axes = mat3(axis0, axis1, axis2);
    vec3 core = half_extent - corner_radius;
    vec3 eye_local = transpose(axes) * (eye - centre);
    vec3 towards = step(core, eye_local) - step(eye_local, -core);
    vec3 corners[6];
    vec3 loop_px[6];
    float area = 0.0;
    for (int i = 0; i < 6; ++i) {
        corners[i] = centre + axes * (loop_corner(i, towards) * core);
        loop_px[i] = disc_pixels(corners[i], corner_radius);
    }
    for (int i = 0; i < 6; ++i) {
        vec2 p = loop_px[i].xy;
        vec2 q = loop_px[(i + 1) % 6].xy;
        area += p.x * q.y - q.x * p.y;
    }
    int slot = int(template_band.x + 0.5);
    if (area < 0.0) {  // clockwise on screen: walk it the other way
        vec3 reversed[6];
        vec3 reversed_corners[6];
        for (int i = 0; i < 6; ++i) {
            reversed[i] = loop_px[5 - i];
            reversed_corners[i] = corners[5 - i];
        }
        loop_px = reversed;
        corners = reversed_corners;
    }
    float smallest = loop_px[0].z;
    float largest = loop_px[0].z;
    vec2 middle = vec2(0.0);
    for (int i = 0; i < 6; ++i) {
        smallest = min(smallest, loop_px[i].z);
        largest = max(largest, loop_px[i].z);
        middle += loop_px[i].xy / 6.0;
    }
    // the arc at this corner turns from the side before it to the side after it (a side
    // of no length, a corner taken twice, turns with the side after it)
    vec3 here = loop_px[slot];
    vec2 before = outward_normal(loop_px[(slot + 5) % 6].xy, here.xy);
    if (before == vec2(0.0)) {
        before = outward_normal(here.xy, loop_px[(slot + 1) % 6].xy);
    }
    vec2 after = outward_normal(here.xy, loop_px[(slot + 1) % 6].xy);
    if (after == vec2(0.0)) {
        after = outward_normal(loop_px[(slot + 1) % 6].xy, loop_px[(slot + 2) % 6].xy);
    }
    float turn = atan(before.x * after.y - before.y * after.x, dot(before, after));
    float angle = atan(before.y, before.x) + max(turn, 0.0) * template_band.y;
    vec2 normal_px = vec2(cos(angle), sin(angle));
    float half_step = 0.5 * max(turn, 0.0) / template_band.w;
    bool outer = template_band.z > 0.5;
    bool ring = smallest >= band_inner_px;
    float reach = outer ? (largest + band_outer_px) / cos(min(half_step, 1.2))
                        : smallest - band_inner_px;
    vec2 pixel = outer || ring ? here.xy + reach * normal_px : middle;

    // the rounded surface's point at this corner under the vertex: its sphere's (the
    // silhouette's, on and outside the outline); the loop's middle: the box's centre
    float across = clamp(reach / max(here.z, 1e-3), 0.0, 1.0);
    vec3 surface = outer || ring
        ? corners[slot] + corner_radius * turned_normal(normal_px,
                                                        normalize(eye - corners[slot]), across)
        : centre;
    vec4 clip = view_projection * vec4(surface, 1.0);
    vec2 ndc = pixel / viewport_size * 2.0 - 1.0;
    vec4 on_ray = inverse_view_projection * vec4(ndc * clip.w, clip.z, clip.w);

    v_colour = colour;
    v_position = on_ray.xyz / on_ray.w;
    v_centre = centre;
    v_axes = axes;
    v_core = core;
    v_loop_px = loop_px;
    gl_Position = vec4(ndc * clip.w, pushed_depth(surface, clip) * clip.w, clip.w);
}
