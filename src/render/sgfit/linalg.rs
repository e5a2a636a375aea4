//! Small dense linear algebra shared by the SG fits of environments and of NDFs: the normal
//! equations' upper triangle mirrored, non-negative least squares by projected coordinate
//! descent, and a Cholesky solve.

/// Adds `w g gᵀ` to the upper triangle of `gram` (`n × n`, row-major, `n = g.len()`), skipping
/// the rows where `g` is 0.
pub(crate) fn add_outer_upper(gram: &mut [f64], g: &[f64], w: f64) {
    let n = g.len();
    for a in 0..n {
        if g[a] == 0.0 {
            continue;
        }
        let wa = w * g[a];
        for b in a..n {
            gram[a * n + b] += wa * g[b];
        }
    }
}

/// Copies the upper triangle of the symmetric `p × p` matrix `a` (row-major) into its lower one.
pub(crate) fn mirror_upper(a: &mut [f64], p: usize) {
    for i in 0..p {
        for j in 0..i {
            a[i * p + j] = a[j * p + i];
        }
    }
}

/// Non-negative least squares `min_{c ≥ 0} cᵀ G c − 2 rhsᵀ c` (`G` = `gram`, `n × n`, symmetric,
/// row-major) by projected coordinate descent from the given `c`: each sweep sets every `c_a` to
/// its exact minimiser given the others, clamped at 0; it stops when the largest relative change
/// `|Δc_a| / (|c_a| + floor)` of a sweep is below `tol`, or after `sweeps` sweeps.
pub(crate) fn nnls_descent(
    gram: &[f64],
    rhs: &[f64],
    c: &mut [f64],
    sweeps: usize,
    tol: f64,
    floor: f64,
) {
    let n = c.len();
    for _ in 0..sweeps {
        let mut change = 0.0f64;
        for a in 0..n {
            let diag = gram[a * n + a];
            if diag <= 0.0 {
                continue;
            }
            let r = rhs[a] - (0..n).map(|b| gram[a * n + b] * c[b]).sum::<f64>();
            let new = (c[a] + r / diag).max(0.0);
            change = change.max((new - c[a]).abs() / (new.abs() + floor));
            c[a] = new;
        }
        if change < tol {
            break;
        }
    }
}

/// Solves `m x = b` in place for a symmetric positive definite `m` (`p × p`, row-major);
/// false if `m` is not numerically positive definite.
pub(crate) fn cholesky_solve(m: &mut [f64], b: &mut [f64], p: usize) -> bool {
    for j in 0..p {
        let mut s = m[j * p + j];
        for k in 0..j {
            s -= m[j * p + k] * m[j * p + k];
        }
        if s <= 0.0 || !s.is_finite() {
            return false;
        }
        let d = s.sqrt();
        m[j * p + j] = d;
        for i in j + 1..p {
            let mut s = m[i * p + j];
            for k in 0..j {
                s -= m[i * p + k] * m[j * p + k];
            }
            m[i * p + j] = s / d;
        }
    }
    for i in 0..p {
        let mut s = b[i];
        for k in 0..i {
            s -= m[i * p + k] * b[k];
        }
        b[i] = s / m[i * p + i];
    }
    for i in (0..p).rev() {
        let mut s = b[i];
        for k in i + 1..p {
            s -= m[k * p + i] * b[k];
        }
        b[i] = s / m[i * p + i];
    }
    true
}
