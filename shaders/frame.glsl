// What every figure shader shares, in one std140 uniform block: the camera, the light and
// the view's sizes, the same for a 2x2's four views and for every frame after the first,
// so the renderer rewrites it only when one of them changes (never between a frame's
// draws: llvmpipe would flush for it). Each view's origin is a plain uniform beside it.
// Included wherever a shader needs any of it; the guard keeps one copy a stage.
#ifndef FRAME_GLSL
#define FRAME_GLSL
layout(std140) uniform Frame {
    mat4 view_projection;
    mat4 inverse_view_projection;
    vec3 light_direction;  // where the light travels, unit length
    float diffuse;
    vec3 eye;              // the camera's position, right-handed frame
    float ambient;
    vec3 camera_right;     // the screen's x and y directions, right-handed frame
    float focal_px;        // pixels spanned by one unit at unit depth
    vec3 camera_up;
    float depth_push_px;   // depth taken this many pixels' worth farther from the eye
    vec2 viewport_size;    // the viewport's size in pixels
    float band_inner_px;   // an edge band's reach inside the outline and outside it
    float band_outer_px;
};
uniform vec2 viewport_origin;  // the view's lower-left pixel in the target
#endif
