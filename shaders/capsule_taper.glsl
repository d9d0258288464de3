// A tapered capsule's outline on screen is the outline of its two end discs (x, y, radius
// in pixels) and their outer tangents. What of it depends on the discs alone, shared by the
// vertex shaders (which hand it on once a primitive) and coverage.glsl.
//
// `frame`: the axis's direction u on screen, and the sine and cosine of the taper angle
// (the tangents touch each disc at (sin, cos) in the frame of u and its normal); `reach`:
// how far along u, measured along the tangent, the band between the discs reaches, or -1
// where one disc holds the other.
void capsule_taper(vec3 a, vec3 b, out vec4 frame, out float reach) {
    vec2 axis = b.xy - a.xy;
    float h = length(axis);
    float dr = a.z - b.z;
    vec2 u = h > 0.0 ? axis / h : vec2(1.0, 0.0);
    float sin_t = h > abs(dr) ? dr / h : 0.0;
    float cos_t = sqrt(1.0 - sin_t * sin_t);
    frame = vec4(u, sin_t, cos_t);
    reach = h > abs(dr) ? h * cos_t : -1.0;
}
