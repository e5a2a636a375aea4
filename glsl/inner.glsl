// Device twins of src/math/convolve.rs and src/math/inner.rs (docs/math.md §4, 5). Included by
// asg.glsl after integral.glsl and product.glsl. Names: GLSL asg_<name> = Rust <name>
// (asg_library.glsl).
#ifndef ASG_INNER_GLSL
#define ASG_INNER_GLSL

// (G * H)(v) ~= c c_H pi/sqrt((l+nu)(m+nu)) G(v; [x,y,z], [l nu/(l+nu), m nu/(m+nu)], 1)
// (docs/math.md §4, the tangent-plane Gaussian convolution; the SG's axis is ignored). The scale is
// kept in log c: log pi - (ln(l+nu) + ln(m+nu))/2. Where the Rust twin returns Error::OutOfDomain
// ((l+nu)(m+nu) = 0: no finite scale) the result's log c is NaN, which the host turns into that
// error. Rust twin: convolve.
Asg asg_convolve(Asg g, AsgSg h) {
    float ln = g.lambda + h.nu;
    float mn = g.mu + h.nu;
    if (!(ln > 0.0 && mn > 0.0)) {
        return Asg(g.x, g.y, g.z, 0.0, 0.0, asg_nan());
    }
    float log_scale = 1.1447298858494002 - 0.5 * (log(ln) + log(mn));
    float lh = g.lambda * h.nu / ln;
    float mh = g.mu * h.nu / mn;
    return asg_from_parts(g.x, g.y, g.z, lh, mh, g.log_c + h.log_c + log_scale);
}

// <G, H> ~= (G * H)(p), the convolution evaluated at the SG's axis (docs/math.md §5). NaN where the
// Rust twin errs (no finite scale, or a value beyond f32). Rust twin: inner_asg_sg.
float asg_inner_asg_sg(Asg g, AsgSg h) {
    Asg c = asg_convolve(g, h);
    // A NaN log c (no finite scale) fails both comparisons; -inf (the zero lobe) passes the first.
    if (!(c.log_c < 0.0) && !(c.log_c >= 0.0)) {
        return asg_nan();
    }
    float v = asg_eval(c, h.p);
    return v <= ASG_F32_MAX ? v : asg_nan();
}

// <G1, G2> ~= integral of the product lobe (docs/math.md §5). NaN where the Rust twin errs.
// Rust twin: inner_asg_asg.
float asg_inner_asg_asg(Asg a, Asg b, uint product_method, uint integral_method) {
    return asg_integral(asg_product(a, b, product_method), integral_method);
}

// Phi(v) = l v.x^2 + m v.y^2 - ln v.z + nu |p - v|^2 in the ASG's local coordinates (+inf outside
// its hemisphere), its tangent gradient and its tangent Hessian in the basis t1, t2 at v
// (docs/math.md §5). Returns (phi, g1, g2) in the vec3 and (h11, h12, h22) through `hess`.
// Rust twin: laplace_sg_terms.
vec3 asg_laplace_sg_terms(float l, float m, float nu, vec3 p, vec3 v, vec3 t1, vec3 t2,
                          out vec3 hess) {
    float vmv = l * v.x * v.x + m * v.y * v.y;
    float phi = v.z > 0.0 ? vmv - log(v.z) + nu * dot(p - v, p - v) : 1.0 / 0.0;
    float vz = max(v.z, 1e-30);
    float g1 = 2.0 * (l * t1.x * v.x + m * t1.y * v.y) - t1.z / vz - 2.0 * nu * dot(t1, p);
    float g2 = 2.0 * (l * t2.x * v.x + m * t2.y * v.y) - t2.z / vz - 2.0 * nu * dot(t2, p);
    float diag = -2.0 * vmv + 1.0 + 2.0 * nu * dot(p, v);
    float h11 = 2.0 * (l * t1.x * t1.x + m * t1.y * t1.y) + t1.z * t1.z / (vz * vz) + diag;
    float h12 = 2.0 * (l * t1.x * t2.x + m * t1.y * t2.y) + t1.z * t2.z / (vz * vz);
    float h22 = 2.0 * (l * t2.x * t2.x + m * t2.y * t2.y) + t2.z * t2.z / (vz * vz) + diag;
    hess = vec3(h11, h12, h22);
    return vec3(phi, g1, g2);
}

// Integral over v.z > 0 of v.z exp(-l v.x^2 - m v.y^2 - nu |p - v|^2) (unit amplitudes, ASG-local
// p): 16-point Gauss-Legendre in theta in [0, pi/2] times 32 azimuths, dv = sin(theta) dtheta dphi.
// Rust twin: hemisphere_rule.
float asg_hemisphere_rule(float l, float m, float nu, vec3 p) {
    const float X[8] = float[8](0.09501250983763744, 0.2816035507792589, 0.4580167776572274,
        0.6178762444026438, 0.755404408355003, 0.8656312023878317, 0.9445750230732326,
        0.9894009349916499);
    const float W[8] = float[8](0.1894506104550685, 0.1826034150449236, 0.1691565193950025,
        0.1495959888165767, 0.1246289712555339, 0.09515851168249278, 0.06225352393864789,
        0.02715245941175409);
    float sum = 0.0;
    for (int k = 0; k < 16; ++k) {
        float x = k < 8 ? -X[k] : X[k - 8];
        float w = W[k < 8 ? k : k - 8];
        float theta = 0.7853981633974483 * (1.0 + x);
        float st = sin(theta);
        float ct = cos(theta);
        float ring = 0.0;
        for (int j = 0; j < 32; ++j) {
            float phi = (float(j) + 0.5) * 0.19634954084936207;
            vec3 v = vec3(st * cos(phi), st * sin(phi), ct);
            vec3 d = p - v;
            ring += ct * exp(max(-l * v.x * v.x - m * v.y * v.y - nu * dot(d, d), ASG_EXP_FLOOR));
        }
        sum += w * st * ring;
    }
    return sum * 0.7853981633974483 * 0.19634954084936207;
}

// <G, H> by the Laplace product of the ASG with the true SG, integrated exactly (docs/math.md
// §5): safeguarded Newton on Phi from the better of the ASG axis and the SG axis, then one ASG at
// the peak with bandwidths (eig(H) - 1)/2 and log c' = log c_G + log c_H - Phi. NaN where the Rust
// twin errs. Rust twin: inner_asg_sg_laplace.
float asg_inner_asg_sg_laplace(Asg g, AsgSg h) {
    if (asg_is_zero(g)) {
        return 0.0;
    }
    vec3 p = vec3(dot(h.p, g.x), dot(h.p, g.y), dot(h.p, g.z));
    vec3 v = vec3(0.0, 0.0, 1.0);
    mat3 f = asg_frame_from_unit_axis(v);
    vec3 hess;
    vec3 cur = asg_laplace_sg_terms(g.lambda, g.mu, h.nu, p, v, f[0], f[1], hess);
    if (p.z > 0.0) {
        mat3 fp = asg_frame_from_unit_axis(p);
        vec3 hp;
        vec3 at_p = asg_laplace_sg_terms(g.lambda, g.mu, h.nu, p, p, fp[0], fp[1], hp);
        if (at_p.x < cur.x) {
            v = p;
            cur = at_p;
            hess = hp;
        }
    }
    for (int it = 0; it < 40; ++it) {
        f = asg_frame_from_unit_axis(v);
        float det = hess.x * hess.z - hess.y * hess.y;
        vec2 s;
        if (hess.x > 0.0 && det > 0.0) {
            s = vec2(-(hess.z * cur.y - hess.y * cur.z), -(hess.x * cur.z - hess.y * cur.y)) / det;
        } else {
            float gn = length(cur.yz);
            if (gn == 0.0) {
                break;
            }
            s = -cur.yz / gn * 0.25;
        }
        float len = length(s);
        if (!(len <= ASG_F32_MAX) || len <= 4.0 * 1.1920929e-7) {
            break;
        }
        if (len > 0.5) {
            s *= 0.5 / len;
        }
        bool moved = false;
        for (int k = 0; k < 30; ++k) {
            vec3 c = normalize(v + f[0] * s.x + f[1] * s.y);
            mat3 fc = asg_frame_from_unit_axis(c);
            vec3 hc;
            vec3 next = asg_laplace_sg_terms(g.lambda, g.mu, h.nu, p, c, fc[0], fc[1], hc);
            if (next.x <= cur.x) {
                v = c;
                cur = next;
                hess = hc;
                moved = true;
                break;
            }
            s *= 0.5;
        }
        if (!moved) {
            break;
        }
    }
    if (!(cur.x <= ASG_F32_MAX)) {
        return 0.0;
    }
    vec4 e = asg_sym2_eigen(hess.x, hess.y, hess.z);
    float bl = max((e.x - 1.0) * 0.5, 0.0);
    float bm = max((e.y - 1.0) * 0.5, 0.0);
    float value;
    if (max(bl, bm) < 64.0) {
        // Wide products: the fixed hemisphere rule (Rust: LAPLACE_WIDE).
        value = asg_hemisphere_rule(g.lambda, g.mu, h.nu, p)
              * exp(max(g.log_c + h.log_c, ASG_EXP_FLOOR));
    } else {
        value = asg_integral_exact(bl, bm) * exp(max(g.log_c + h.log_c - cur.x, ASG_EXP_FLOOR));
    }
    return value <= ASG_F32_MAX ? value : asg_nan();
}

#endif
