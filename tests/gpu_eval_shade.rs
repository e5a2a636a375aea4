//! `asg eval` op `shade` on the GPU (`asg::render::point_gpu::ShadePoints`,
//! `glsl/shade_points.comp`) against `--backend cpu` on a sample of requests, and the operator
//! against the render path's own pixels (`render_gpu`, the same `asg_shade_asg`) for the same
//! points, on lavapipe (or `ASG_DEVICE`) with the validation layer on and silent (checked on
//! the binary's stderr, where src/main.rs's logger prints them as `vulkan: ` lines, and on the
//! tests' own validated contexts).
//!
//! Without a Vulkan device the tests print `SKIP: ...` and pass, unless `CI` is set or
//! `ASG_REQUIRE_GPU=1`: then a missing device fails them.
#![cfg(feature = "cli")]

mod common_gpu;
#[path = "common/stderr.rs"]
mod stderr;

use std::io::Write;
use std::process::{Command, Stdio};

use asg::math::warp::WarpMethod;
use asg::render::features::Features;
use asg::render::material::Prepared;
use asg::render::method::{Shading, ShadingMethod};
use asg::render::point_gpu::{ShadePoints, ShadeQuery};
use asg::render::raytrace::{render_gpu, LOBE_COUNT_MAX};
use asg::render::scene::{Camera, Environment, Light, Material, Ndf, Object, Plane, Scene};
use asg::render::sgfit::RgbSg;
use asg::render::trace::{intersect, CameraBasis};
use asg::stream::dispatch::{gpu_batch, BatchKey};
use asg::stream::{parse_line, Answer, Request};
use asg::Vec3;
use common_gpu::{context, with_context};
use serde_json::{json, Value};

/// Runs `asg eval <args>` on `input` with validation on; returns the answers and stderr.
fn eval(args: &[&str], input: &str) -> (Vec<Value>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_asg"))
        .arg("eval")
        .args(args)
        .env("ASG_VALIDATION", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starting asg");
    let mut stdin = child.stdin.take().expect("stdin");
    let input = input.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().expect("waiting for asg");
    writer.join().expect("writer").expect("writing stdin");
    let stdout = String::from_utf8(out.stdout).expect("UTF-8");
    let answers = stdout
        .lines()
        .map(|l| serde_json::from_str(l).expect("answer is JSON"))
        .collect();
    (answers, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Validation messages (`vulkan: ` lines on stderr): none allowed.
fn assert_no_validation_messages(stderr: &str) {
    let messages = stderr::validation_messages(stderr);
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages.join("\n")
    );
}

fn rot(v: Vec3<f64>, axis: Vec3<f64>, angle: f64) -> Vec3<f64> {
    // Rodrigues.
    let (s, c) = angle.sin_cos();
    v * c + axis.cross(v) * s + axis * axis.dot(v) * (1.0 - c)
}

/// A tilted frame `[t, b, n]`.
fn frame() -> [Vec3<f64>; 3] {
    let a = Vec3::new(0.3, -0.5, 0.8).normalize();
    let r = |v: Vec3<f64>| rot(v, a, 0.7);
    [
        r(Vec3::new(1.0, 0.0, 0.0)),
        r(Vec3::new(0.0, 1.0, 0.0)),
        r(Vec3::new(0.0, 0.0, 1.0)),
    ]
}

/// The sampled materials: GGX (anisotropic, Smith, Fresnel), Beckmann (no Smith, no Fresnel),
/// Ashikhmin–Shirley (anisotropic, Fresnel), sharp isotropic GGX; diffuse `kd` added.
fn materials(kd: f64) -> Vec<Value> {
    let d = [kd, 0.5 * kd, 0.25 * kd];
    vec![
        json!({"diffuse": d, "specular": [1.0, 0.9, 0.8], "ndf": {"model": "ggx", "ax": 0.2,
               "ay": 0.5}, "fresnel": [0.04, 0.05, 0.06], "shadowing": true}),
        json!({"diffuse": d, "specular": [1.0, 1.0, 1.0],
               "ndf": {"model": "beckmann", "ax": 0.1, "ay": 0.1}}),
        json!({"diffuse": d, "specular": [0.8, 0.8, 0.8], "ndf": {"model": "ashikhmin-shirley",
               "nu": 100.0, "nv": 20.0}, "fresnel": [0.9, 0.8, 0.7]}),
        json!({"diffuse": d, "specular": [1.0, 1.0, 1.0], "ndf": {"model": "ggx", "ax": 0.05,
               "ay": 0.05}, "fresnel": [0.04, 0.04, 0.04], "shadowing": true}),
    ]
}

/// The sample: every material with and without diffuse, views θo ∈ {0, 45, 70, 85, 89}° (the
/// plane of incidence 30° off the tangent), three SG lights (sharp near the mirror direction,
/// medium off it, a wide sky) and, for odd views, a directional light; every GPU method.
/// `nu_scale` scales every SG's bandwidth (the deliberately wrong input).
fn requests(nu_scale: f64) -> Vec<Value> {
    let [t, b, n] = frame();
    let mut out = Vec::new();
    for method in GPU_METHODS {
        for kd in [0.0, 0.2] {
            for mat in materials(kd) {
                for (k, deg) in [0.0f64, 45.0, 70.0, 85.0, 89.0].into_iter().enumerate() {
                    let az = rot(t, n, 30f64.to_radians());
                    let o = rot(n, az.cross(n).normalize(), deg.to_radians()).normalize();
                    let mirror = (n * (2.0 * n.dot(o)) - o).normalize();
                    let side = rot(mirror, az, 0.15).normalize();
                    let off = rot(n, b, -0.6).normalize();
                    let mut r = json!({"op": "shade", "method": method, "material": mat,
                        "t": t.to_array(), "b": b.to_array(), "n": n.to_array(), "o": o.to_array(),
                        "sgs": [{"p": side.to_array(), "nu": 300.0 * nu_scale, "c": [3.0, 2.0, 1.0]},
                                {"p": off.to_array(), "nu": 12.0 * nu_scale, "c": [0.5, 1.0, 1.5]},
                                {"p": n.to_array(), "nu": 0.6 * nu_scale, "c": [0.3, 0.3, 0.4]}]});
                    if k % 2 == 1 {
                        r["lights"] = json!([{"direction": rot(n, t, 0.5).to_array(),
                                              "radiance": [2.0, 1.5, 1.0]}]);
                    }
                    out.push(r);
                }
            }
        }
    }
    out
}

fn lines(reqs: &[Value]) -> String {
    reqs.iter().map(|r| format!("{r}\n")).collect()
}

fn rgb(answer: &Value) -> [f64; 3] {
    let v = answer["value"]
        .as_array()
        .unwrap_or_else(|| panic!("no value: {answer}"));
    [0, 1, 2].map(|k| v[k].as_f64().expect("number"))
}

/// `max_k |a_k − b_k| / max_k |b_k|` (0 where both are black).
fn rel(a: [f64; 3], b: [f64; 3]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let d = (0..3).fold(0.0f64, |m, k| m.max((a[k] - b[k]).abs()));
    if d == 0.0 {
        0.0
    } else {
        d / scale.max(1e-30)
    }
}

/// The GPU methods of [`requests`], in the order of [`BOUNDS`].
const GPU_METHODS: [&str; 3] = ["cubature", "paper", "fast"];

/// Bounds of `--backend gpu` against `--backend cpu` (relative to the point's brightest
/// channel), measured on lavapipe on [`requests`] with a margin: `paper` 1.3e-6 (the same
/// pipeline in f32); `cubature` specular only 9.3e-6 (the cubature in f32), with diffuse 8.9e-6
/// (the diffuse integral `asg_diffuse_integral` in f32 beside it); `fast` specular only 9.5e-4,
/// with diffuse 2.3e-4: at the normal view under the wide sky lobe (`o = p = n`, `ν = 0.6`),
/// where the f64 twin itself moves by 1.2e-3 in `a` and 5.4e-3 in `b` when `o` tilts by 1e-7
/// (its horizon cut is skipped where the product lobe's mean is exactly the horizon disc's
/// centre), and f32 places it 1e-8 off; elsewhere 1e-5 and below.
const PAPER: f64 = 5e-6;
const CUBATURE_SPECULAR: f64 = 2e-5;
const CUBATURE_DIFFUSE: f64 = 2e-5;
const FAST_SPECULAR: f64 = 2e-3;
const FAST_DIFFUSE: f64 = 1e-3;

/// Per method of [`GPU_METHODS`]: the bounds specular only, with diffuse.
const BOUNDS: [[f64; 2]; 3] = [
    [CUBATURE_SPECULAR, CUBATURE_DIFFUSE],
    [PAPER, PAPER],
    [FAST_SPECULAR, FAST_DIFFUSE],
];

#[test]
fn gpu_backend_shade_matches_the_cpu_backend() {
    let Some(ctx) = context() else { return };
    drop(ctx);

    let reqs = requests(1.0);
    let (gpu, stderr) = eval(&["--backend", "gpu"], &lines(&reqs));
    assert_no_validation_messages(&stderr);
    let (cpu, _) = eval(&["--backend", "cpu"], &lines(&reqs));
    let (wrong, _) = eval(&["--backend", "cpu"], &lines(&requests(1.05)));
    assert_eq!((gpu.len(), cpu.len()), (reqs.len(), reqs.len()));
    // The worst error per (method, diffuse).
    let mut worst = [[0.0f64; 2]; 3];
    for (i, r) in reqs.iter().enumerate() {
        let m = GPU_METHODS
            .iter()
            .position(|&m| r["method"] == m)
            .expect("a GPU method");
        let d = usize::from(r["material"]["diffuse"][0].as_f64() != Some(0.0));
        worst[m][d] = worst[m][d].max(rel(rgb(&gpu[i]), rgb(&cpu[i])));
    }
    eprintln!(
        "gpu vs cpu, worst [specular only, with diffuse]: cubature {:?}, paper {:?}, fast {:?}",
        worst[0], worst[1], worst[2]
    );
    for (m, bounds) in BOUNDS.iter().enumerate() {
        for (d, &bound) in bounds.iter().enumerate() {
            let e = worst[m][d];
            assert!(e < bound, "method {m} diffuse {d}: {e} >= {bound}");
            assert!(
                e > bound / 100.0,
                "method {m} diffuse {d}: {e} far below {bound}"
            );
        }
    }
    // The bounds can fail: the GPU against the CPU on SGs 5 % sharper is off by more, on most
    // requests (the median of the lit ones).
    let mut off: Vec<f64> = reqs
        .iter()
        .enumerate()
        .filter(|(i, r)| r["method"] == "cubature" && rgb(&cpu[*i]).iter().any(|&v| v > 0.0))
        .map(|(i, _)| rel(rgb(&gpu[i]), rgb(&wrong[i])))
        .collect();
    off.sort_by(f64::total_cmp);
    let median = off[off.len() / 2];
    assert!(median > CUBATURE_DIFFUSE, "wrong input only {median} off");
    // Besides the binary's stderr: the same batches once more through the backend's dispatch
    // on the test's own validated context, answering as the binary did.
    with_context(|ctx| {
        let parsed: Vec<Request<f32>> = reqs
            .iter()
            .map(|r| {
                let p = parse_line::<f32>(r.to_string().as_bytes()).expect("not blank");
                p.request.expect("valid")
            })
            .collect();
        for method in GPU_METHODS {
            let idx: Vec<usize> = (0..reqs.len())
                .filter(|&i| reqs[i]["method"] == method)
                .collect();
            let jobs: Vec<&Request<f32>> = idx.iter().map(|&i| &parsed[i]).collect();
            let answers = gpu_batch(ctx, BatchKey::of(jobs[0]), &jobs);
            for (&i, a) in idx.iter().zip(answers) {
                let Ok(Answer::Rgb(v)) = a else {
                    panic!("{a:?}")
                };
                let f32s = |x: [f64; 3]| x.map(|c| c as f32);
                assert_eq!(f32s(v), f32s(rgb(&gpu[i])), "request {i}");
            }
        }
    });
}

#[test]
fn gpu_backend_refuses_what_the_gpu_has_not_and_checks_as_the_cpu() {
    let Some(ctx) = context() else { return };
    drop(ctx);
    let base = requests(1.0).swap_remove(0);
    let with = |method: &str, nu: f64| {
        let mut r = base.clone();
        r["method"] = json!(method);
        r["sgs"][1]["nu"] = json!(nu);
        r
    };
    // The same bad light seen from below the surface: black on the CPU (nothing integrated).
    let mut below = with("cubature", 0.0);
    below["o"] = json!(base["n"]
        .as_array()
        .expect("n")
        .iter()
        .map(|x| -x.as_f64().expect("number"))
        .collect::<Vec<_>>());
    let reqs = [
        with("reference", 12.0),
        with("tok24", 12.0),
        with("paper-peak", 12.0),
        with("cubature", 0.0),
        with("cubature", 12.0),
        below,
    ];
    let (gpu, stderr) = eval(&["--backend", "gpu"], &lines(&reqs));
    assert_no_validation_messages(&stderr);
    let (cpu, _) = eval(&["--backend", "cpu"], &lines(&reqs));
    let err = |a: &Value| a["error"].as_str().unwrap_or("").to_string();
    assert!(err(&gpu[0]).contains("reference is CPU only"), "{}", gpu[0]);
    for a in &gpu[1..3] {
        assert!(
            err(a).contains(
                "is CPU only (it has no GPU kernel); the GPU shades by cubature, fast, paper"
            ),
            "{a}"
        );
    }
    // A bad light: the CPU's very error; the good line after it is answered.
    assert_eq!(err(&gpu[3]), err(&cpu[3]));
    assert!(err(&gpu[3]).contains("nu 0"), "{}", gpu[3]);
    assert!(rel(rgb(&gpu[4]), rgb(&cpu[4])) < CUBATURE_SPECULAR);
    assert_eq!((rgb(&gpu[5]), rgb(&cpu[5])), ([0.0; 3], [0.0; 3]));
}

/// A plane scene seen from `elevation` degrees above it, for the render path.
fn plane_scene(material: Material, lights: Vec<Light>, elevation: f64) -> Scene {
    let e = elevation.to_radians();
    Scene {
        camera: Camera {
            eye: [0.0, -3.0 * e.cos(), 3.0 * e.sin()],
            target: [0.0, 0.0, 0.0],
            up: [0.0, 0.0, 1.0],
            fov_deg: 40.0,
            width: 8,
            height: 8,
        },
        environment: Environment::default(),
        sg_lobes: 3,
        lights,
        materials: vec![material],
        objects: vec![Object {
            sphere: None,
            plane: Some(Plane {
                point: [0.0, 0.0, 0.0],
                normal: [0.0, 0.0, 1.0],
                tangent: Some([0.8, 0.6, 0.0]),
            }),
            material: 0,
            tangent_axis: None,
        }],
    }
}

/// Bounds of the operator against the render path's pixels at the same points (relative to the
/// brightest channel; the points from the f64 trace, the pixels from the f32 one, so the view
/// differs by f32 rounding): measured on lavapipe, `cubature` 2.2e-6, `paper` 1.8e-6, `fast`
/// 8.0e-6 (and against the CPU render twin, `Shading::shade` in f64: 1.9e-6, 1.1e-6, 8.2e-6).
const RENDER_CUBATURE: f64 = 1e-5;
const RENDER_PAPER: f64 = 1e-5;
const RENDER_FAST: f64 = 3e-5;
const RENDER_FAST_CPU: f64 = 3e-5;

#[test]
fn shade_points_is_the_render_paths_pixel_at_the_same_point() {
    let sgs = vec![
        RgbSg::new(Vec3::new(0.2, 0.5, 0.8).normalize(), 200.0, [3.0, 2.0, 1.0]).unwrap(),
        RgbSg::new(Vec3::new(-0.4, 0.3, 0.5).normalize(), 10.0, [0.5, 1.0, 1.5]).unwrap(),
        RgbSg::new(Vec3::new(0.0, 0.0, 1.0), 0.6, [0.3, 0.3, 0.4]).unwrap(),
    ];
    let lights = vec![Light {
        direction: [0.3, 0.6, 0.74],
        radiance: [2.0, 1.5, 1.0],
    }];
    let mats = [
        Material {
            diffuse: [0.2, 0.1, 0.05],
            specular: [1.0, 0.9, 0.8],
            ndf: Ndf::Ggx { ax: 0.2, ay: 0.5 },
            fresnel: Some([0.04, 0.05, 0.06]),
            shadowing: true,
        },
        Material {
            diffuse: [0.0; 3],
            specular: [1.0; 3],
            ndf: Ndf::Beckmann { ax: 0.1, ay: 0.1 },
            fresnel: None,
            shadowing: false,
        },
        Material {
            diffuse: [0.1; 3],
            specular: [0.8; 3],
            ndf: Ndf::AshikhminShirley {
                nu: 100.0,
                nv: 20.0,
            },
            fresnel: Some([0.9, 0.8, 0.7]),
            shadowing: false,
        },
    ];
    with_context(|ctx| {
        let mut worst = [0.0f64; 3];
        let mut cpu_worst = [0.0f64; 3];
        let mut wrong_off = Vec::new();
        // The wrong input: every SG 5 % sharper.
        let sharper: Vec<RgbSg> = sgs
            .iter()
            .map(|s| RgbSg {
                nu: 1.05 * s.nu,
                ..*s
            })
            .collect();
        for (m, method) in [
            ShadingMethod::Cubature,
            ShadingMethod::Paper,
            ShadingMethod::Fast,
        ]
        .into_iter()
        .enumerate()
        {
            for mat in &mats {
                for elevation in [60.0, 12.0] {
                    let scene = plane_scene(mat.clone(), lights.clone(), elevation);
                    let prepared = vec![Prepared::new(mat).unwrap()];
                    let features = Features::general(WarpMethod::Full, 3, 1, LOBE_COUNT_MAX as u32)
                        .with_method(method);
                    let pixels = render_gpu(ctx, &scene, &prepared, &sgs, &features)
                        .unwrap()
                        .value;
                    let cam = CameraBasis::new(&scene.camera);
                    let eye = Vec3::from_array(scene.camera.eye);
                    let (w, h) = (scene.camera.width as usize, scene.camera.height as usize);
                    let mut hits = Vec::new();
                    for y in 0..h {
                        for x in 0..w {
                            let dir = cam.ray(x as f64 + 0.5, y as f64 + 0.5);
                            if let Some(hit) = intersect(&scene, eye, dir) {
                                hits.push((y * w + x, hit.frame, (eye - hit.point).normalize()));
                            }
                        }
                    }
                    assert!(hits.len() > 8, "{} hits", hits.len());
                    let op = ShadePoints { method };
                    let run = |sgs: &[RgbSg]| {
                        let q: Vec<_> = hits
                            .iter()
                            .map(|&(_, frame, o)| ShadeQuery {
                                frame,
                                o,
                                material: &prepared[0],
                                sgs,
                                lights: &lights,
                            })
                            .collect();
                        ctx.run(&op, &q).unwrap()
                    };
                    let (got, wrong) = (run(&sgs), run(&sharper));
                    for (k, &(px, f, o)) in hits.iter().enumerate() {
                        let p = pixels[px];
                        assert_eq!(p[3], 1.0, "pixel {px} is a hit in both traces");
                        let pixel = [p[0], p[1], p[2]].map(f64::from);
                        let g = got[k].map(f64::from);
                        worst[m] = worst[m].max(rel(g, pixel));
                        let cpu = Shading::new(method, &sgs, &lights)
                            .shade(&f, o, &prepared[0])
                            .unwrap();
                        cpu_worst[m] = cpu_worst[m].max(rel(g, cpu));
                        wrong_off.push(rel(wrong[k].map(f64::from), pixel));
                    }
                }
            }
        }
        eprintln!(
            "op vs render pixels: cubature {:.2e}, paper {:.2e}, fast {:.2e}; op vs CPU render \
             twin: cubature {:.2e}, paper {:.2e}, fast {:.2e}",
            worst[0], worst[1], worst[2], cpu_worst[0], cpu_worst[1], cpu_worst[2]
        );
        for (e, bound) in [
            (worst[0], RENDER_CUBATURE),
            (worst[1], RENDER_PAPER),
            (worst[2], RENDER_FAST),
        ] {
            assert!(e < bound && e > bound / 100.0, "{e} vs {bound}");
        }
        assert!(
            cpu_worst[0] < RENDER_CUBATURE
                && cpu_worst[1] < RENDER_PAPER
                && cpu_worst[2] < RENDER_FAST_CPU
                && cpu_worst[2] > RENDER_FAST_CPU / 100.0,
            "{cpu_worst:?}"
        );
        // The bounds can fail: the operator on SGs 5 % sharper is off by more on most points.
        wrong_off.sort_by(f64::total_cmp);
        let median = wrong_off[wrong_off.len() / 2];
        assert!(
            median > 10.0 * RENDER_CUBATURE,
            "wrong input only {median} off"
        );
    });
}
