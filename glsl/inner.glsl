// Device twins of src/math/convolve.rs and src/math/inner.rs (docs/math.md §4, 5). Included by
// asg.glsl after integral.glsl and product.glsl.
#ifndef ASG_INNER_GLSL
#define ASG_INNER_GLSL

// (G * H)(v) ~= c c_H pi/sqrt((l+nu)(m+nu)) G(v; [x,y,z], [l nu/(l+nu), m nu/(m+nu)], 1)
// (docs/math.md §4, the tangent-plane Gaussian convolution; the SG's axis is ignored). The scale is
// kept in log c: log pi - (ln(l+nu) + ln(m+nu))/2. Where the Rust twin returns Error::OutOfDomain
// ((l+nu)(m+nu) = 0: no finite scale) the result's log c is NaN, which the host turns into that
// error. Rust twin: convolve.
Asg convolve(Asg g, Sg h) {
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
float inner_asg_sg(Asg g, Sg h) {
    Asg c = convolve(g, h);
    // A NaN log c (no finite scale) fails both comparisons; -inf (the zero lobe) passes the first.
    if (!(c.log_c < 0.0) && !(c.log_c >= 0.0)) {
        return asg_nan();
    }
    float v = asg_eval(c, h.p);
    return v <= 3.4e38 ? v : asg_nan();
}

// <G1, G2> ~= integral of the product lobe (docs/math.md §5). NaN where the Rust twin errs.
// Rust twin: inner_asg_asg.
float inner_asg_asg(Asg a, Asg b, uint product_method, uint integral_method) {
    return integral(product(a, b, product_method), integral_method);
}

#endif
