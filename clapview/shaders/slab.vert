#version 330 core
// A rounded box: the template is a cube-sphere whose vertices carry a unit normal and the
// sign of the core-box corner they belong to; faces between duplicated rows come out flat.
//
// For analytic edge coverage the surface is pushed out by `dilation_px` pixels (in, where
// negative; never past the core box), keeping the exact surface's depth, and the
// core box (the box the corner radius is swept around) is handed on: its eight corners
// projected to pixels (x, y, corner radius), and its frame for the view ray's own test.

#include "grown_surface.glsl"

in vec3 template_normal;
in vec3 template_sign;

in vec3 centre;           // per instance, right-handed frame
in vec3 axis0;            // the box's own axes (a right-handed triple)
in vec3 axis1;
in vec3 axis2;
in vec3 half_extent;      // to the surface, corner radius included
in float corner_radius;
in vec3 colour;

out vec3 v_normal;
flat out vec3 v_colour;  // one colour a primitive: not interpolated
out vec3 v_position;         // the fragment's point, right-handed frame
flat out vec3 v_centre;
flat out mat3 v_axes;
flat out vec3 v_core;        // the core box's half extents
flat out vec3 v_corners_px[8];  // corner i has the sign of bit k of i along axis k
flat out int v_outline_edges;   // bit 3i + k: the edge from corner i along axis k outlines it

void main() {
    vec3 core = half_extent - corner_radius;
    vec3 local = template_sign * core + corner_radius * template_normal;
    mat3 axes = mat3(axis0, axis1, axis2);
    vec3 normal = axes * template_normal;
    vec3 position = centre + axes * local;
    vec4 clip = view_projection * vec4(position, 1.0);
    float offset = dilation_offset(clip, corner_radius);
    // the projection is linear before the divide: a corner's clip position is the
    // centre's plus or minus each half axis's
    vec4 centre_clip = view_projection * vec4(centre, 1.0);
    mat4 half_axes_clip = view_projection * mat4(vec4(axis0 * core.x, 0.0),
                                                 vec4(axis1 * core.y, 0.0),
                                                 vec4(axis2 * core.z, 0.0), vec4(0.0));
    for (int i = 0; i < 8; ++i) {
        vec3 sign = vec3(float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1)) * 2.0 - 1.0;
        vec4 corner = centre_clip + half_axes_clip * vec4(sign, 0.0);
        v_corners_px[i] = vec3(clip_to_pixels(corner), corner_radius * focal_px / corner.w);
    }
    // flat faces keep their normal; the rounded edges and corners (a normal off every
    // axis) turn like a cylinder or sphere of the corner radius
    bool rounded = dot(step(1e-4, abs(template_normal)), vec3(1.0)) >= 2.0;
    v_normal = rounded ? normal_at_pixel(normal, position, corner_radius, offset) : normal;
    // An edge of the core box outlines it on screen where one of its two faces turns to
    // the eye and the other away: those edges (four or six) bound its projection, a
    // convex polygon, and only they need testing. (A face turns to the eye where the eye
    // lies beyond its plane; between a pair of planes neither face does.)
    vec3 eye_local = transpose(axes) * (eye - centre);
    vec3 towards = step(core, eye_local) - step(eye_local, -core);  // +1, -1, or 0 between
    int edges = 0;
    for (int i = 0; i < 8; ++i) {
        vec3 sign = vec3(float(i & 1), float((i >> 1) & 1), float((i >> 2) & 1)) * 2.0 - 1.0;
        for (int k = 0; k < 3; ++k) {
            if ((i & (1 << k)) != 0) {
                continue;
            }
            // the edge runs along axis k; its faces are the corner's sides on the other two
            int k1 = (k + 1) % 3;
            int k2 = (k + 2) % 3;
            bool sees1 = towards[k1] == sign[k1];
            bool sees2 = towards[k2] == sign[k2];
            if (sees1 != sees2) {
                edges |= 1 << (3 * i + k);
            }
        }
    }
    v_outline_edges = edges;
    v_colour = colour;
    v_position = position + normal * offset;
    v_centre = centre;
    v_axes = axes;
    v_core = core;
    gl_Position = grown_clip(position, clip, normal, offset);
}
