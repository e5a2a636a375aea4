//! Per-point shading against ground truth on the single-light grid (`asg::render::grid`).

use asg::render::grid::{self, Record};
use asg::render::point::PointMethod;

const METHODS: [PointMethod; 3] = [
    PointMethod::Cubature,
    PointMethod::Tok24,
    PointMethod::Paper,
];

/// Runs the grid cases on all cores.
fn run(cases: &[grid::Case], perturb: Option<(PointMethod, f64)>) -> Vec<Record> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunks: Vec<_> = cases.chunks(cases.len().div_ceil(threads).max(1)).collect();
    std::thread::scope(|s| {
        let hs: Vec<_> = chunks
            .iter()
            .map(|c| {
                s.spawn(move || {
                    c.iter()
                        .map(|c| grid::run_case(c, &METHODS, perturb).expect("grid case"))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    })
}

/// The full grid's table (every case, every method): the README's numbers.
/// `cargo test --release --features render --test shade_point -- --ignored --nocapture full_grid`
#[test]
#[ignore]
fn full_grid() {
    let cases = grid::cases();
    let t = std::time::Instant::now();
    let records = run(&cases, None);
    println!("{} cases in {:.1?}", cases.len(), t.elapsed());
    println!("{}", grid::table(&records, &METHODS));
    if let Ok(path) = std::env::var("ASG_GRID_CSV") {
        std::fs::write(path, grid::csv(&records)).unwrap();
    }
}

/// A sample for exploring: every `ASG_GRID_STRIDE`-th case.
#[test]
#[ignore]
fn sample_grid() {
    let stride: usize = std::env::var("ASG_GRID_STRIDE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(17);
    let cases: Vec<_> = grid::cases().into_iter().step_by(stride).collect();
    let t = std::time::Instant::now();
    let records = run(&cases, None);
    println!("{} cases in {:.1?}", cases.len(), t.elapsed());
    println!("{}", grid::table(&records, &METHODS));
    let mut worst: Vec<_> = records
        .iter()
        .filter_map(|r| {
            r.errors(PointMethod::Cubature)
                .map(|e| (e[0].abs().max(e[1].abs()), r))
        })
        .collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (e, r) in worst.iter().take(8) {
        println!(
            "{e:.3} {:?} ref {:?} vals {:?}",
            r.case, r.reference, r.values
        );
    }
}
