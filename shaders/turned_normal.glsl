// The normal of a sphere or cylinder seen at a pixel `across` of the way (0 to 1) from the
// middle of its outline on screen to the outline, where the outline's outward direction on
// screen is `outward_px`: from `toward_eye` (unit: the eye's direction there) it turns
// towards that outward direction, taken into the view across the eye's direction. Shared
// by the coverage shaders (at a fragment) and the edge bands (at a vertex).

#include "frame.glsl"

vec3 turned_normal(vec2 outward_px, vec3 toward_eye, float across) {
    vec3 lateral = outward_px.x * camera_right + outward_px.y * camera_up;
    lateral = normalize(lateral - toward_eye * dot(lateral, toward_eye));
    return across * lateral + sqrt(1.0 - across * across) * toward_eye;
}
