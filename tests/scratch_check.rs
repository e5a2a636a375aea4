use asg::math::integral::*;
fn i1d(l: f64, m: f64) -> f64 {
    let n = 400_000;
    let mut s = 0.0;
    for i in 0..n {
        let ph = (i as f64 + 0.5) * 0.5 * std::f64::consts::PI / n as f64;
        let k = l * ph.cos().powi(2) + m * ph.sin().powi(2);
        s += if k > 0.0 { -(-k).exp_m1() / (2.0 * k) } else { 0.5 };
    }
    4.0 * s * 0.5 * std::f64::consts::PI / n as f64
}
#[test]
fn scratch() {
    let mus = [1e-3, 0.1, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0];
    for &m in &mus {
        let (mut wq, mut wc) = (0.0f64, 0.0f64);
        let mut l = m;
        while l < 1e6 {
            let ex = i1d(l, m);
            wq = wq.max((integral_quadrature(l, m) / ex - 1.0).abs());
            wc = wc.max((integral_closed(l, m, K3::Curvature, f_exact) / ex - 1.0).abs());
            l *= 1.15;
        }
        println!("mu={m}: quad {wq:.2e} closed-k3 {wc:.2e}");
    }
}
