// Analytic edge coverage, shared by capsule.frag and slab_coverage.frag.
//
// A primitive is drawn in two passes. The first draws its surface shrunk by half a pixel,
// opaque and depth-tested, so it writes only pixels the primitive covers fully. The second
// draws a band around its outline on screen (capsule_band.vert, slab_band.vert) through
// this code: each fragment knows how far its pixel's centre lies inside the primitive's
// outline on screen, in pixels (negative outside), so what share of the pixel the
// primitive covers, and blends that share over
// whatever the first pass left behind it. Four MSAA samples give five levels of coverage;
// this gives the exact share.

#include "frame.glsl"

flat in vec3 v_colour;
in vec3 v_position;            // the fragment's point: on the surface, or on its view ray

out vec4 f_colour;

#include "capsule_taper.glsl"
#include "turned_normal.glsl"

const float DEEP_INSIDE_PX = 1e4;  // coverage 1

// This fragment's pixel centre in pixels from the viewport's corner: outlines are
// computed there, not in the target's pixels, so that a view's coverage does not depend
// on where in a frame it lies (a 2x2 quadrant's is the single view's: subtracting a whole
// number is exact, while a larger coordinate would round differently).
vec2 pixel_in_viewport() {
    return gl_FragCoord.xy - viewport_origin;
}

// Where a pixel lies against an outline on screen: the signed distance to it (pixels,
// negative inside), the outline's outward direction there, and the radius (pixels) of
// the disc or band that forms that stretch of it.
struct Outline {
    float distance;
    vec2 outward;
    float radius;
};

// The outline of a tapered capsule: two discs, each (x, y, radius), and the band between
// their outer tangents, with what depends on the discs alone (capsule_taper) computed
// once.
Outline tapered_outline(vec2 p, vec3 a, vec3 b, vec4 frame, float reach) {
    if (reach < 0.0) {  // one disc holds the other
        vec3 big = a.z >= b.z ? a : b;
        vec2 from_centre = p - big.xy;
        float r = length(from_centre);
        return Outline(r - big.z, r > 0.0 ? from_centre / r : vec2(1.0, 0.0), big.z);
    }
    vec2 u = frame.xy;
    vec2 side = vec2(-u.y, u.x);
    vec2 rel = p - a.xy;
    float across = dot(rel, side);
    vec2 q = vec2(dot(rel, u), abs(across));  // along, across the axis
    // beyond either touching point of the tangent a disc is nearest
    float along = q.x * frame.w - q.y * frame.z;
    if (along < 0.0) {
        float r = length(rel);
        return Outline(r - a.z, r > 0.0 ? rel / r : -u, a.z);
    }
    if (along > reach) {
        vec2 from_b = p - b.xy;
        float r = length(from_b);
        return Outline(r - b.z, r > 0.0 ? from_b / r : u, b.z);
    }
    vec2 outward = frame.z * u + frame.w * (across < 0.0 ? -side : side);
    return Outline(q.x * frame.z + q.y * frame.w - a.z, outward, mix(a.z, b.z, along / reach));
}

Outline capsule_outline(vec2 p, vec3 a, vec3 b) {
    vec4 frame;
    float reach;
    capsule_taper(a, b, frame, reach);
    return tapered_outline(p, a, b, frame, reach);
}

// The normal at a pixel this near an outline, taking the surface there for the sphere or
// cylinder of the outline's radius: far more exact, so close to an outline, than a normal
// interpolated over a tessellated (and grown) surface, whose facets turn fastest there.
vec3 outline_normal(Outline outline, float inside_px) {
    float across = clamp(1.0 - inside_px / max(outline.radius, 1e-3), 0.0, 1.0);
    return turned_normal(outline.outward, normalize(eye - v_position), across);
}

// `normal`: unit length (outline_normal's is by construction)
void shade(float inside_px, vec3 normal) {
    float coverage = clamp(inside_px + 0.5, 0.0, 1.0);
    float lambert = max(dot(normal, -light_direction), 0.0);
    f_colour = vec4(v_colour * (ambient + diffuse * lambert), coverage);
}
