//! The bulk section of `asg bench`: the workloads at the sizes a user would call `asg::bulk` or
//! the device for (one lobe × millions of directions, a million element-wise pairs, a million
//! integrals and ASG·SG inner products, the shading's light loop): the plain loop of
//! [`super::peers`], the library's scalar CPU code, `asg::bulk` (on the harness's instruction
//! set) and the device side by side, interleaved, each writing a plain `f32` (or RGB) output
//! (the table's element-wise rows run on its small batches and write `Option<f32>`).

use std::time::{Duration, Instant};

use asg::bulk::Dirs;
use asg::math::inner::{inner_asg_rgb_sgs, inner_asg_sg_paper};
use asg::math::integral::{integral, IntegralMethod};
use asg::math::{Asg, Sg, Vec3};
use asg::reference;

use super::gpu::{self, Device};
use super::harness::{Backend, Harness, Row};
use super::inputs::{class_of, inner_sg_inputs, lobe, round, round_v, Class, Rng};
use super::measure::{rel, stats};
use super::peers::{
    arr, plain_eval, plain_inner_sg, plain_integral, plain_light_sum, plain_lights, rgb_error,
    PlainLight, PlainLobe, PlainSg, PLAIN,
};
use super::timing::Throughput;

/// A pass over a whole bulk batch, returning the device time where there is one.
type Pass<'a> = Box<dyn FnMut() -> asg::Result<Option<Duration>> + 'a>;

/// One variant of the bulk section.
struct Variant<'a> {
    workload: &'a str,
    method: &'static str,
    backend: Backend,
    /// Values per pass.
    values: usize,
    /// Bytes each value moves in this backend's layout (inputs read + output written).
    bytes: usize,
    /// Errors of the first values.
    errs: Vec<Option<f64>>,
    pass: Pass<'a>,
}

/// A bulk workload's row and the bytes each of its values moves.
pub struct BulkRow {
    /// The row (op = the workload).
    pub row: Row,
    /// Bytes the backend's layout moves per value (inputs read + output written).
    pub bytes_per_value: usize,
}

/// Sample size of the bulk rows' errors (the first values of each pass, against f64).
const BULK_ERR: usize = 4096;

/// Relative errors of `values` against `truth`, leaving out directions where the lobe is 0
/// (behind it) or below f64's range.
fn bulk_errors(truth: &[f64], values: impl Iterator<Item = f32>) -> Vec<Option<f64>> {
    truth
        .iter()
        .zip(values)
        .filter(|(t, _)| **t > 1e-300)
        .map(|(t, o)| rel(f64::from(o), *t))
        .collect()
}

/// A CPU variant: `f` over `xs` on the pool into its own preallocated output.
fn cpu_variant<'a, I: Sync>(
    h: &'a Harness,
    (workload, method, backend): (&'a str, &'static str, Backend),
    xs: &'a [I],
    bytes: usize,
    truth: &[f64],
    f: impl Fn(&I) -> f32 + Sync + 'a,
) -> Variant<'a> {
    let errs = bulk_errors(truth, xs.iter().map(&f));
    let mut out = vec![0f32; xs.len()];
    Variant {
        workload,
        method,
        backend,
        values: xs.len(),
        bytes,
        errs,
        pass: Box::new(move || {
            h.pool.map_into(xs, &mut out, &f);
            Ok(None)
        }),
    }
}

/// A library bulk CPU variant: `f` fills the whole output (on the pool, which `asg::bulk`'s rayon
/// calls run on); a failed call fails the row.
fn bulk_variant<'a>(
    h: &'a Harness,
    (workload, method): (&'a str, &'static str),
    values: usize,
    bytes: usize,
    truth: &[f64],
    f: impl Fn(&mut [f32]) -> asg::Result<()> + Sync + 'a,
) -> Variant<'a> {
    let mut out = vec![0f32; values];
    let errs = match h.pool.install(|| f(&mut out)) {
        Ok(()) => bulk_errors(truth, out.iter().copied()),
        Err(_) => bulk_errors(truth, std::iter::repeat(f32::NAN)),
    };
    Variant {
        workload,
        method,
        backend: Backend::CpuBulk,
        values,
        bytes,
        errs,
        pass: Box::new(move || h.pool.install(|| f(&mut out)).map(|()| None)),
    }
}

/// A device variant: `call(true)` on the first values for the errors, `call(false)` the pass.
fn gpu_variant<'a>(
    (workload, method): (&'a str, &'static str),
    values: usize,
    bytes: usize,
    truth: &[f64],
    call: impl Fn(bool) -> Device<f32> + 'a,
) -> Variant<'a> {
    let errs = match call(true) {
        Ok(t) => bulk_errors(truth, t.value.into_iter()),
        Err(_) => bulk_errors(truth, std::iter::repeat(f32::NAN)),
    };
    Variant {
        workload,
        method,
        backend: Backend::Gpu,
        values,
        bytes,
        errs,
        pass: Box::new(move || call(false).map(|t| t.device_time)),
    }
}

/// Sample size of the bulk integral and inner-product rows' errors (their reference is a
/// quadrature per element).
const BULK_REF: usize = 256;

/// The integral methods of the bulk rows: the exact one and the paper's (the plain loop's
/// formula).
const BULK_INTEGRALS: [IntegralMethod; 2] = [IntegralMethod::Exact, IntegralMethod::Simple];

/// The workloads at bulk sizes: eval of one lobe at `n_dirs` directions and of `n_pairs`
/// element-wise (lobe, direction) pairs (four lobes in turn), `n_pairs` integrals (exact and
/// simple), `n_pairs` ASG·SG inner products (convolution route) and the shading's light loop
/// ([`LightBatch`]: `n_pairs / 16` lobes × 24 lights), each by the plain loop, the
/// library's scalar CPU code, `asg::bulk` (eval at directions also from structure-of-arrays
/// directions, method `SoA`) and the device. Every round runs every variant once (after one
/// warm-up round), so machine noise hits them alike. Errors: the first [`BULK_ERR`] eval values
/// against the f64 definition (those where it is not 0), the first [`BULK_REF`] integrals and
/// inner products against `asg::reference`.
pub fn rows(h: &Harness, n_pairs: usize, n_dirs: usize) -> Vec<BulkRow> {
    let light = LightBatch::new(h, n_pairs / 16, 24);
    let mut rng = Rng::new(0x5eed_b01c);
    let lobes: Vec<(Asg<f64>, Asg<f32>)> = (0..4)
        .map(|_| round(&lobe(&mut rng, Class::Ordinary)))
        .collect();
    let dirs: Vec<(Vec3<f64>, Vec3<f32>)> = (0..n_dirs.max(n_pairs))
        .map(|_| round_v(rng.unit()))
        .collect();
    let d32: Vec<Vec3<f32>> = dirs[..n_dirs].iter().map(|d| d.1).collect();
    let d_plain: Vec<[f32; 3]> = d32.iter().map(|v| arr(*v)).collect();
    let soa: [Vec<f32>; 3] = [
        d32.iter().map(|v| v.x).collect(),
        d32.iter().map(|v| v.y).collect(),
        d32.iter().map(|v| v.z).collect(),
    ];
    let (one, one_plain) = (lobes[0].1, PlainLobe::of(&lobes[0].1));
    let pair_lobes: Vec<Asg<f32>> = (0..n_pairs).map(|i| lobes[i % 4].1).collect();
    let pair_dirs: Vec<Vec3<f32>> = dirs[..n_pairs].iter().map(|d| d.1).collect();
    let pair_lib: Vec<(Asg<f32>, Vec3<f32>)> = pair_lobes
        .iter()
        .copied()
        .zip(pair_dirs.iter().copied())
        .collect();
    let pair_plain: Vec<(PlainLobe, [f32; 3])> = pair_lib
        .iter()
        .map(|(a, v)| (PlainLobe::of(a), arr(*v)))
        .collect();
    let truth_dirs: Vec<f64> = dirs
        .iter()
        .take(n_dirs.min(BULK_ERR))
        .map(|d| lobes[0].0.eval(d.0))
        .collect();
    let truth_pairs: Vec<f64> = (0..n_pairs.min(BULK_ERR))
        .map(|i| lobes[i % 4].0.eval(dirs[i].0))
        .collect();
    let plain_bytes = std::mem::size_of::<PlainLobe>() + 12 + 4;
    let lib_bytes = std::mem::size_of::<Asg<f32>>() + std::mem::size_of::<Vec3<f32>>() + 4;
    let dirs_label = format!("eval 1 lobe × {n_dirs} dirs");
    let pairs_label = format!("eval {n_pairs} pairs");
    let (wd, wp) = (dirs_label.as_str(), pairs_label.as_str());
    // Integrals and inner products of a million elements, the table's mix of ordinary and sharp
    // inputs.
    let mut rng = Rng::new(0x5eed_b01d);
    let ints: Vec<(Asg<f64>, Asg<f32>)> = (0..n_pairs)
        .map(|i| round(&lobe(&mut rng, class_of(i, true))))
        .collect();
    let int32: Vec<Asg<f32>> = ints.iter().map(|l| l.1).collect();
    let int_plain: Vec<PlainLobe> = int32.iter().map(PlainLobe::of).collect();
    let truth_ints: Vec<f64> = h.pool.map(&ints[..n_pairs.min(BULK_REF)], &|(a, _)| {
        reference::integral_1d(a.lambda(), a.mu()).value * a.c()
    });
    let sgs: Vec<_> = (0..n_pairs)
        .map(|i| inner_sg_inputs(&mut rng, class_of(i, true)))
        .collect();
    let (sg_a, sg_s): (Vec<Asg<f32>>, Vec<Sg<f32>>) = sgs.iter().map(|x| x.1).unzip();
    let sg_lib: Vec<(Asg<f32>, Sg<f32>)> = sgs.iter().map(|x| x.1).collect();
    let sg_plain: Vec<(PlainLobe, PlainSg)> = sg_lib
        .iter()
        .map(|(a, s)| (PlainLobe::of(a), PlainSg::of(s)))
        .collect();
    let truth_sgs: Vec<f64> = h.pool.map(&sgs[..n_pairs.min(BULK_REF)], &|((a, s), _)| {
        reference::inner_asg_sg(a, s).value
    });
    let int_label = format!("integral {n_pairs} lobes");
    let sg_label = format!("inner asg.sg {n_pairs} pairs");
    let (wi, ws) = (int_label.as_str(), sg_label.as_str());
    let bulk = h.bulk;
    let mut variants = vec![
        cpu_variant(
            h,
            (wd, PLAIN, Backend::Plain),
            &d_plain,
            16,
            &truth_dirs,
            |v| plain_eval(&one_plain, *v),
        ),
        cpu_variant(h, (wd, "-", Backend::CpuF32), &d32, 16, &truth_dirs, |v| {
            one.eval(*v)
        }),
        bulk_variant(h, (wd, "-"), n_dirs, 16, &truth_dirs, |o| {
            bulk.eval(&one, Dirs::Vec3(&d32), o)
        }),
        bulk_variant(h, (wd, "SoA"), n_dirs, 16, &truth_dirs, |o| {
            bulk.eval(&one, Dirs::soa(&soa[0], &soa[1], &soa[2]), o)
        }),
        cpu_variant(
            h,
            (wp, PLAIN, Backend::Plain),
            &pair_plain,
            plain_bytes,
            &truth_pairs,
            |(l, v)| plain_eval(l, *v),
        ),
        cpu_variant(
            h,
            (wp, "-", Backend::CpuF32),
            &pair_lib,
            lib_bytes,
            &truth_pairs,
            |(a, v)| a.eval(*v),
        ),
        bulk_variant(h, (wp, "-"), n_pairs, lib_bytes, &truth_pairs, |o| {
            bulk.eval_each(&pair_lobes, Dirs::Vec3(&pair_dirs), o)
        }),
    ];
    let lobe_bytes = std::mem::size_of::<Asg<f32>>() + 4;
    let plain_lobe_bytes = std::mem::size_of::<PlainLobe>() + 4;
    variants.push(cpu_variant(
        h,
        (wi, PLAIN, Backend::Plain),
        &int_plain,
        plain_lobe_bytes,
        &truth_ints,
        plain_integral,
    ));
    for m in BULK_INTEGRALS {
        variants.push(cpu_variant(
            h,
            (wi, m.name(), Backend::CpuF32),
            &int32,
            lobe_bytes,
            &truth_ints,
            move |a| integral(a, m).unwrap_or(f32::NAN),
        ));
        let l = &int32;
        variants.push(bulk_variant(
            h,
            (wi, m.name()),
            n_pairs,
            lobe_bytes,
            &truth_ints,
            move |o| bulk.integral(l, m, o),
        ));
    }
    let sg_bytes = std::mem::size_of::<Asg<f32>>() + std::mem::size_of::<Sg<f32>>() + 4;
    let plain_sg_bytes = std::mem::size_of::<(PlainLobe, PlainSg)>() + 4;
    variants.extend([
        cpu_variant(
            h,
            (ws, PLAIN, Backend::Plain),
            &sg_plain,
            plain_sg_bytes,
            &truth_sgs,
            |(l, s)| plain_inner_sg(l, s),
        ),
        cpu_variant(
            h,
            (ws, "-", Backend::CpuF32),
            &sg_lib,
            sg_bytes,
            &truth_sgs,
            |(a, s)| inner_asg_sg_paper(a, s).unwrap_or(f32::NAN),
        ),
        bulk_variant(h, (ws, "-"), n_pairs, sg_bytes, &truth_sgs, |o| {
            bulk.inner_asg_sg(&sg_a, &sg_s, o)
        }),
    ]);
    if let Some(ctx) = h.gpu.as_ref() {
        let one = std::slice::from_ref(&lobes[0].1);
        let (kd, kp) = (truth_dirs.len(), truth_pairs.len());
        let d32 = &d32;
        variants.push(gpu_variant(
            (wd, "-"),
            n_dirs,
            16,
            &truth_dirs,
            move |first| gpu::eval_directions(ctx, one, if first { &d32[..kd] } else { d32 }),
        ));
        let (l, d) = (&pair_lobes, &pair_dirs);
        variants.push(gpu_variant(
            (wp, "-"),
            n_pairs,
            gpu::eval_bytes_per_value(),
            &truth_pairs,
            move |first| {
                let n = if first { kp } else { n_pairs };
                gpu::eval(ctx, &l[..n], &d[..n])
            },
        ));
        let first = |f: bool, k: usize| if f { k } else { n_pairs };
        let (ki, ks) = (truth_ints.len(), truth_sgs.len());
        for m in BULK_INTEGRALS {
            let l = &int32;
            variants.push(gpu_variant(
                (wi, m.name()),
                n_pairs,
                gpu::LOBE_BYTES + 4,
                &truth_ints,
                move |f| gpu::integral(ctx, &l[..first(f, ki)], m),
            ));
        }
        let (a, s) = (&sg_a, &sg_s);
        variants.push(gpu_variant(
            (ws, "-"),
            n_pairs,
            gpu::LOBE_BYTES + gpu::SG_BYTES + 4,
            &truth_sgs,
            move |f| {
                let n = first(f, ks);
                gpu::inner_asg_sg(ctx, &a[..n], &s[..n])
            },
        ));
    }
    variants.extend(light.variants(h));
    interleave(h, variants)
}

/// Sample size of the bulk light loop's errors (a quadrature per lobe and light).
const LIGHT_REF: usize = 32;

/// The shading's light loop at a bulk size: lobes (the integral classes) against lights of the
/// fitted kind (one axis and bandwidth per light, RGB amplitudes), with the reference sums of
/// the first [`LIGHT_REF`] lobes.
struct LightBatch {
    lobes: Vec<Asg<f32>>,
    plain_lobes: Vec<PlainLobe>,
    lights: Vec<[Sg<f32>; 3]>,
    plain_lights: Vec<PlainLight>,
    truth: Vec<[f64; 3]>,
    workload: String,
}

impl LightBatch {
    /// `n` lobes against `k` lights.
    fn new(h: &Harness, n: usize, k: usize) -> Self {
        let mut rng = Rng::new(0x5eed_116b);
        let lights64: Vec<[Sg<f64>; 3]> = (0..k)
            .map(|_| {
                let (axis, nu) = (rng.unit(), rng.log_range(1.0, 1e3));
                [0, 1, 2].map(|_| Sg::new(axis, nu, rng.range(0.1, 1.0)).expect("light"))
            })
            .collect();
        let lights: Vec<[Sg<f32>; 3]> = lights64.iter().map(|l| l.map(|s| s.cast())).collect();
        let (l64, lobes): (Vec<Asg<f64>>, Vec<Asg<f32>>) = (0..n)
            .map(|i| round(&lobe(&mut rng, class_of(i, true))))
            .unzip();
        let truth = h.pool.map(&l64[..n.min(LIGHT_REF)], &|g| {
            // One quadrature per light: its channels differ only in amplitude.
            let mut t = [0.0; 3];
            for l in &lights64 {
                let unit = Sg::new(l[0].axis(), l[0].nu(), 1.0).expect("light");
                let v = reference::inner_asg_sg(g, &unit).value;
                for (t, s) in t.iter_mut().zip(l) {
                    *t += s.c() * v;
                }
            }
            t
        });
        let plain_lights = plain_lights(&lights);
        Self {
            plain_lobes: lobes.iter().map(PlainLobe::of).collect(),
            lobes,
            lights,
            plain_lights,
            truth,
            workload: format!("shading light loop {n} lobes × {k} lights"),
        }
    }

    /// Relative L2 errors of the first RGB sums.
    fn errs(&self, values: &[[f32; 3]]) -> Vec<Option<f64>> {
        let f64s = |v: &[f32; 3]| v.map(f64::from);
        (self.truth.iter().zip(values))
            .map(|(t, v)| rgb_error(f64s(v), *t))
            .collect()
    }

    /// Plain loop, library scalar, `asg::bulk` and (with a device) the device's light loop.
    fn variants<'a>(&'a self, h: &'a Harness) -> Vec<Variant<'a>> {
        let (n, w) = (self.lobes.len(), self.workload.as_str());
        let bytes = std::mem::size_of::<Asg<f32>>() + 12;
        let k = self.truth.len();
        let variant = |method, backend, errs, pass| Variant {
            workload: w,
            method,
            backend,
            values: n,
            bytes,
            errs,
            pass,
        };
        let scalar = |g: &Asg<f32>| inner_asg_rgb_sgs(g, &self.lights).unwrap_or([f32::NAN; 3]);
        let (o_plain, o_scalar, o_bulk) =
            (vec![[0f32; 3]; n], vec![[0f32; 3]; n], vec![[0f32; 3]; n]);
        let bulk = h.bulk;
        let mut first = vec![[0f32; 3]; k];
        let bulk_errs = match bulk.inner_asg_rgb_sgs(&self.lobes[..k], &self.lights, &mut first) {
            Ok(()) => self.errs(&first),
            Err(_) => vec![None; k],
        };
        let plain_first: Vec<[f32; 3]> = self.plain_lobes[..k]
            .iter()
            .map(|l| plain_light_sum(l, &self.plain_lights))
            .collect();
        let scalar_first: Vec<[f32; 3]> = self.lobes[..k].iter().map(scalar).collect();
        let mut v = vec![
            variant(PLAIN, Backend::Plain, self.errs(&plain_first), {
                let mut o = o_plain;
                Box::new(move || {
                    h.pool.map_into(&self.plain_lobes, &mut o, &|l| {
                        plain_light_sum(l, &self.plain_lights)
                    });
                    Ok(None)
                }) as Pass<'a>
            }),
            variant("-", Backend::CpuF32, self.errs(&scalar_first), {
                let mut o = o_scalar;
                Box::new(move || {
                    h.pool.map_into(&self.lobes, &mut o, &scalar);
                    Ok(None)
                })
            }),
            variant("-", Backend::CpuBulk, bulk_errs, {
                let mut o = o_bulk;
                Box::new(move || {
                    h.pool
                        .install(|| bulk.inner_asg_rgb_sgs(&self.lobes, &self.lights, &mut o))
                        .map(|()| None)
                })
            }),
        ];
        if let Some(ctx) = h.gpu.as_ref() {
            let errs = match gpu::light_loop(ctx, &self.lobes[..k], &self.lights) {
                Ok(t) => self.errs(&t.value),
                Err(_) => vec![None; k],
            };
            v.push(variant(
                "-",
                Backend::Gpu,
                errs,
                Box::new(move || {
                    gpu::light_loop(ctx, &self.lobes, &self.lights).map(|t| t.device_time)
                }),
            ));
        }
        v
    }
}

/// Runs every variant once per round (round 0 untimed), then makes their rows.
fn interleave(h: &Harness, mut variants: Vec<Variant<'_>>) -> Vec<BulkRow> {
    let runs = h.cfg.runs;
    let mut wall: Vec<Vec<Duration>> = vec![Vec::new(); variants.len()];
    let mut device: Vec<Vec<Duration>> = vec![Vec::new(); variants.len()];
    let mut failed = vec![false; variants.len()];
    for round in 0..=runs {
        for (k, v) in variants.iter_mut().enumerate() {
            let t = Instant::now();
            match (v.pass)() {
                Ok(d) if round > 0 => {
                    wall[k].push(t.elapsed());
                    device[k].extend(d);
                }
                Ok(_) => {}
                Err(e) => {
                    if !failed[k] {
                        h.pb.println(format!(
                            "{} on {}: failed: {e}",
                            v.workload,
                            v.backend.name()
                        ));
                    }
                    failed[k] = true;
                }
            }
        }
    }
    variants
        .into_iter()
        .enumerate()
        .map(|(k, v)| {
            let (failed_n, median_err, max_err) = stats(&v.errs);
            let ok = !failed[k];
            BulkRow {
                row: Row {
                    op: v.workload.to_string(),
                    method: v.method.to_string(),
                    backend: v.backend,
                    samples: v.errs.len(),
                    failed: failed_n,
                    median_err,
                    max_err,
                    batch: v.values,
                    wall: Throughput::of(v.values, &wall[k]).filter(|_| ok),
                    device: Throughput::of(v.values, &device[k]).filter(|_| ok),
                },
                bytes_per_value: v.bytes,
            }
        })
        .collect()
}
