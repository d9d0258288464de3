// A capsule's per-instance attributes (the instance buffer's layout), right-handed frame.
in vec4 start_radius;     // xyz, radius
in vec4 end_radius;
in vec3 colour;
