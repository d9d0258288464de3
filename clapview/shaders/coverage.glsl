// Analytic edge coverage, shared by capsule_coverage.frag and slab_coverage.frag.
//
// A primitive is drawn in two passes. The first draws its surface shrunk by half a pixel,
// opaque and depth-tested, so it writes only pixels the primitive covers fully. The second
// draws it grown by a pixel and a half through this code: each fragment knows how far its
// pixel's centre lies inside the primitive's silhouette, in pixels (negative outside), so
// what share of the pixel the primitive covers, and blends that share over whatever the
// first pass left nearer than it. Four MSAA samples give five levels of coverage; this
// gives the exact share.

uniform vec3 light_direction;  // where the light travels, unit length
uniform float diffuse;
uniform float ambient;

in vec3 v_normal;
in vec3 v_colour;

out vec4 f_colour;

// Signed distance from p to the union of two discs and the band between their outer
// tangents (the outline of a tapered capsule), each disc given as (x, y, radius).
float capsule_distance(vec2 p, vec3 a, vec3 b) {
    vec2 axis = b.xy - a.xy;
    float h = length(axis);
    float dr = a.z - b.z;
    if (h <= abs(dr)) {  // one disc holds the other
        vec3 big = dr >= 0.0 ? a : b;
        return length(p - big.xy) - big.z;
    }
    vec2 u = axis / h;
    vec2 rel = p - a.xy;
    vec2 q = vec2(dot(rel, u), abs(dot(rel, vec2(-u.y, u.x))));  // along, across the axis
    // The tangent touches disc a at a.z * n and disc b at (h, 0) + b.z * n, with
    // n = (sin, cos) of the taper angle; beyond either touching point a disc is nearest.
    float sin_t = dr / h;
    float cos_t = sqrt(1.0 - sin_t * sin_t);
    float along = q.x * cos_t - q.y * sin_t;
    if (along < 0.0) return length(q) - a.z;
    if (along > h * cos_t) return length(q - vec2(h, 0.0)) - b.z;
    return q.x * sin_t + q.y * cos_t - a.z;
}

void shade(float inside_px) {
    float coverage = clamp(inside_px + 0.5, 0.0, 1.0);
    float lambert = max(dot(normalize(v_normal), -light_direction), 0.0);
    f_colour = vec4(v_colour * (ambient + diffuse * lambert), coverage);
}
