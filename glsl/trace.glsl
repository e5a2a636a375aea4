// The ray tracer of the shading application (the main job, glsl/shade.comp): the scene's camera,
// spheres and planes. A producer of G-buffer texels: shade.comp traces a ray with
// asg_intersect and shades the hit with asg_shade_gbuffer (gbuffer.glsl), the entry the G-buffer
// pass (gbuffer.comp) and a host's own shaders call. Not part of the host library
// (asg_library.glsl): a host has its own geometry.
//
// Names: GLSL asg_<name> is the Rust <module>::<name> named in each comment; types Asg<Name>,
// constants ASG_<NAME> (see asg_library.glsl).
//
// The includer defines ASG_TRACE_SET and ASG_TRACE_BINDING first: the scene is then the two
// std430 storage buffers at bindings ASG_TRACE_BINDING (AsgShadeHeader asg_header) and
// ASG_TRACE_BINDING + 1 (AsgObjectPacked asg_objects[]) of that set (the structs of
// shading_layout.glsl; src/render/raytrace.rs GpuShadeHeader, GpuObject).
#ifndef ASG_TRACE_GLSL
#define ASG_TRACE_GLSL

#if !defined(ASG_TRACE_SET) || !defined(ASG_TRACE_BINDING)
#error "trace.glsl: define ASG_TRACE_SET and ASG_TRACE_BINDING (the scene buffers) first"
#endif

#include "shading.glsl"

layout(std430, set = ASG_TRACE_SET, binding = ASG_TRACE_BINDING) readonly buffer AsgHeader {
    AsgShadeHeader asg_header;
};
layout(std430, set = ASG_TRACE_SET, binding = ASG_TRACE_BINDING + 1) readonly buffer AsgObjects {
    AsgObjectPacked asg_objects[];
};

// The unit direction through the image point (x, y) in pixels ((0, 0) = top left).
// Rust twin: render::trace::CameraBasis::ray.
vec3 asg_camera_ray(AsgShadeHeader cam, float x, float y) {
    float sx = 2.0 * x / float(cam.size.x) - 1.0;
    float sy = 1.0 - 2.0 * y / float(cam.size.y);
    return normalize(cam.forward.xyz + cam.right.xyz * sx + cam.up.xyz * sy);
}

// The least ray parameter t of a hit (a ray does not hit the surface it starts on). Rust twin:
// render::trace::RAY_EPSILON.
const float ASG_RAY_EPSILON = 1e-9;

// The nearest hit of origin + t dir (t > ASG_RAY_EPSILON, dir unit) among the header's objects. Spheres use
// the stable discriminant r^2 - |oc - (oc.dir) dir|^2 (Hearn-Baker; the same number as the Rust
// twin's b^2 - (|oc|^2 - r^2) without its cancellation) and the normal normalize(oc + t dir).
// Rust twin: render::trace::intersect.
AsgHit asg_intersect(vec3 origin, vec3 dir) {
    bool found = false;
    float best_t = 0.0;
    vec3 best_n = vec3(0.0, 0.0, 1.0);
    vec3 best_tangent = vec3(0.0);
    uint material = 0u;
    uint count = asg_header.size.z;
    for (uint k = 0u; k < count; ++k) {
        AsgObjectPacked ob = asg_objects[k];
        float t;
        vec3 n;
        vec3 tangent;
        if (ob.info.x == ASG_OBJECT_SPHERE) {
            vec3 oc = origin - ob.a.xyz;
            float r = ob.a.w;
            float b = dot(oc, dir);
            vec3 perp = oc - dir * b;
            float disc = r * r - dot(perp, perp);
            if (disc < 0.0) {
                continue;
            }
            float sq = sqrt(disc);
            t = -b - sq > ASG_RAY_EPSILON ? -b - sq : -b + sq;
            if (t <= ASG_RAY_EPSILON) {
                continue;
            }
            n = normalize(oc + dir * t);
            tangent = cross(ob.b.xyz, n);
        } else {
            n = ob.b.xyz;
            float denom = dot(dir, n);
            if (abs(denom) < 1e-12) {
                continue;
            }
            t = dot(ob.a.xyz - origin, n) / denom;
            if (t <= ASG_RAY_EPSILON) {
                continue;
            }
            tangent = ob.c.xyz;
        }
        if (!found || t < best_t) {
            found = true;
            best_t = t;
            best_n = n;
            best_tangent = tangent;
            material = ob.info.y;
        }
    }
    return AsgHit(found, best_t, origin + dir * best_t, asg_tangent_frame(best_n, best_tangent),
               material);
}

#endif
