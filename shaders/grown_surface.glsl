// What the vertex shaders share: projection to pixels; for analytic coverage's opaque pass
// (capsule.vert, slab.vert) a surface point pulled in along its normal by `-dilation_px`
// pixels, keeping the exact surface's depth, and the normal the exact surface has where it
// lands; for its edge bands, depth pushed back.

#include "frame.glsl"

uniform float dilation_px;  // 0 draws the exact surface; < 0 shrinks it (its pass's own)

// A clip position in pixels from the viewport's corner.
vec2 clip_to_pixels(vec4 clip) {
    return (clip.xy / clip.w * 0.5 + 0.5) * viewport_size;
}

// A sphere's disc on screen: its centre's pixel (x, y) and its radius in pixels there.
vec3 disc_pixels(vec3 centre, float radius) {
    vec4 clip = view_projection * vec4(centre, 1.0);
    return vec3(clip_to_pixels(clip), radius * focal_px / clip.w);
}

// How far (world units) a point at `clip` moves for `dilation_px`: never in past `radius`.
float dilation_offset(vec4 clip, float radius) {
    return max(dilation_px * clip.w / focal_px, -radius);
}

// The clip position of the exact surface point `exact` (at `clip`) moved `offset` along
// its normal n, at the exact surface's depth, so that occlusion (a joint, a piece through
// another) is decided where the exact surfaces decide it.
vec4 grown_clip(vec3 exact, vec4 clip, vec3 n, float offset) {
    if (dilation_px == 0.0) {
        return clip;
    }
    vec4 dilated = view_projection * vec4(exact + n * offset, 1.0);
    return vec4(dilated.xy, clip.z / clip.w * dilated.w, dilated.w);
}

// The depth (NDC z) of `point` (at `clip`) taken `depth_push_px` pixels' worth farther
// from the eye: the edge bands' (capsule_band.vert, slab_band.vert), so that a surface's
// own inside, drawn by the opaque pass, rejects its band there.
float pushed_depth(vec3 point, vec4 clip) {
    vec3 away = normalize(point - eye) * (depth_push_px * clip.w / focal_px);
    vec4 pushed = view_projection * vec4(point + away, 1.0);
    return pushed.z / pushed.w;
}

// The normal the exact surface has at the pixel where a vertex pushed `offset` along its
// normal n lands: for a sphere or cylinder of radius r seen from afar, the part of the
// normal across the view scales by (r + offset) / r.
vec3 normal_at_pixel(vec3 n, vec3 exact, float radius, float offset) {
    if (offset == 0.0 || radius <= 0.0) {
        return n;
    }
    vec3 toward_eye = normalize(eye - exact);
    float facing = dot(n, toward_eye);
    vec3 across = (n - toward_eye * facing) * ((radius + offset) / radius);
    float across2 = dot(across, across);
    if (across2 > 1.0) {
        across /= sqrt(across2);
        across2 = 1.0;
    }
    return across + toward_eye * (sign(facing) * sqrt(1.0 - across2));
}
