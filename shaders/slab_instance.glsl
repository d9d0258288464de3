// A rounded box's per-instance attributes (the instance buffer's layout), right-handed frame.
in vec3 centre;
in vec3 axis0;            // the box's own axes (a right-handed triple)
in vec3 axis1;
in vec3 axis2;
in vec3 half_extent;      // to the surface, corner radius included
in float corner_radius;
in vec3 colour;
