//! The ops of the interface described for people: request and answer shapes and what each
//! computes (`asg eval --help`, and the "known ops" and shapes named in error messages).

/// One operator of the interface. (`about` may hold line breaks.)
#[derive(Clone, Copy, Debug)]
pub struct OpInfo {
    /// The `"op"` value.
    pub name: &'static str,
    /// The request's shape, as in docs/eval.md.
    pub request: &'static str,
    /// The answer's shape.
    pub answer: &'static str,
    /// What it computes.
    pub about: &'static str,
}

/// An ASG's shape in requests.
pub const ASG_SHAPE: &str = r#"{"x":[..],"y":[..],"z":[..],"lambda":L,"mu":M,"c":C}"#;
/// An SG's shape in requests.
pub const SG_SHAPE: &str = r#"{"p":[..],"nu":N,"c":C}"#;

/// Every op of the contract, in the order of docs/eval.md (an op with two request forms has two
/// entries).
pub const OPS: &[OpInfo] = &[
    OpInfo {
        name: "eval",
        request: r#"{"op":"eval","asg":ASG,"v":[x,y,z]}"#,
        answer: r#"{"value":F}"#,
        about: "the ASG's value G(v) at the unit direction v (paper Eq. 1)",
    },
    OpInfo {
        name: "integral",
        request: r#"{"op":"integral","asg":ASG[,"method":M]}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of the ASG over the sphere",
    },
    OpInfo {
        name: "product",
        request: r#"{"op":"product","a":ASG,"b":ASG[,"method":M]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "one ASG approximating a(v)*b(v)",
    },
    OpInfo {
        name: "convolve",
        request: r#"{"op":"convolve","asg":ASG,"sg":SG}"#,
        answer: r#"{"asg":ASG}"#,
        about: "one ASG approximating the ASG convolved with the SG as a kernel (its p ignored)",
    },
    OpInfo {
        name: "inner",
        request: r#"{"op":"inner","asg":ASG,"sg":SG[,"method":M]}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of asg(v)*sg(v) over the sphere",
    },
    OpInfo {
        name: "inner",
        request: r#"{"op":"inner","a":ASG,"b":ASG[,"method":M][,"integral_method":M]}"#,
        answer: r#"{"value":F}"#,
        about: "the integral of a(v)*b(v): the integral of the product lobe",
    },
    OpInfo {
        name: "ndf",
        request: r#"{"op":"ndf","model":"ashikhmin-shirley","nu":NU,"nv":NV,"t":[..],"b":[..],"n":[..]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "the Ashikhmin-Shirley NDF as one lobe in half-vector space (ref. 6.1): frame \
                [t,b,n],\nbandwidths [nu/2,nv/2], c = sqrt((nu+1)(nv+1))/(2 pi); nu, nv >= 0; \
                t, b, n orthonormal\n(like an ASG's x, y, z)",
    },
    OpInfo {
        name: "ndf",
        request: r#"{"op":"ndf","model":"beckmann"|"ggx","ax":AX,"ay":AY,"t":[..],"b":[..],"n":[..]}"#,
        answer: r#"{"asg":ASG} (beckmann) | {"asgs":[ASG,ASG,ASG]} (ggx)"#,
        about: "(extension) anisotropic Beckmann as one lobe [1/ax^2,1/ay^2], c = 1/(pi ax ay),\n\
                or GGX as a sum of 3 lobes on the frame [t,b,n] (ref. 6.1); ax, ay > 0, and <= 1 \
                for ggx",
    },
    OpInfo {
        name: "warp",
        request: r#"{"op":"warp","ndf":ASG,"o":[x,y,z][,"method":M]}"#,
        answer: r#"{"asg":ASG}"#,
        about: "the NDF lobe warped to incident-light space for the unit view o (paper Eq. 25, \
                suppl. Eq. 9-11,\nref. 6.2): axis 2(o.z)z - o, amplitude unchanged, no Jacobian \
                applied; a back-facing lobe\n(o.z <= 0) gives the zero lobe (c = 0, log_c null)",
    },
    OpInfo {
        name: "shade",
        request: r#"{"op":"shade","material":MAT,"t":[..],"b":[..],"n":[..],"o":[..],"sgs":[{"p":[..],"nu":N,"c":[r,g,b]},..][,"lights":[{"direction":[..],"radiance":[r,g,b]},..]][,"method":M]}"#,
        answer: r#"{"value":[r,g,b]}"#,
        about: "the radiance leaving a surface point towards o: the integral of L(i) f(i,o) (n.i)+ \
                plus diffuse,\nMAT the scene format's material object, the SGs c*exp(2 nu (v.p - 1)); \
                methods: Shade methods below",
    },
];

/// The op names, comma-separated, each once.
pub fn known_ops() -> String {
    let mut names: Vec<&str> = OPS.iter().map(|o| o.name).collect();
    names.dedup();
    names.join(", ")
}

/// The request shapes of op `name` (` or `-separated), if it is one.
pub fn shape_of_op(name: &str) -> Option<String> {
    let shapes: Vec<&str> = OPS
        .iter()
        .filter(|o| o.name == name)
        .map(|o| o.request)
        .collect();
    (!shapes.is_empty()).then(|| shapes.join(" or "))
}
