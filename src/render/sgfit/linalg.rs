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

/// Bounded least squares `min_{0 ≤ c ≤ hi} cᵀ G c − 2 rhsᵀ c` (`G` = `gram`, `n × n`, symmetric,
/// row-major; `hi = ∞` for plain non-negative least squares) by projected coordinate descent from
/// the given `c`: each sweep sets every `c_a` to its exact minimiser given the others, clamped to
/// `[0, hi]`, so the objective never rises; it stops when the largest relative change
/// `|Δc_a| / (|c_a| + floor)` of a sweep is below `tol`, or after `sweeps` sweeps. A column whose
/// diagonal is below `1e-12` of the largest (a lobe the data barely sees, where `r / diag` would
/// be any number) is left where it is.
pub(crate) fn nnls_descent(
    gram: &[f64],
    rhs: &[f64],
    c: &mut [f64],
    hi: f64,
    sweeps: usize,
    tol: f64,
    floor: f64,
) {
    let n = c.len();
    let dmax = (0..n).map(|a| gram[a * n + a]).fold(0.0f64, f64::max);
    for _ in 0..sweeps {
        let mut change = 0.0f64;
        for a in 0..n {
            let diag = gram[a * n + a];
            if diag.is_nan() || diag <= 1e-12 * dmax {
                continue;
            }
            let row = &gram[a * n..(a + 1) * n];
            let r = rhs[a] - row.iter().zip(c.iter()).map(|(g, x)| g * x).sum::<f64>();
            let new = (c[a] + r / diag).clamp(0.0, hi);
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

#[cfg(test)]
mod tests {
    use super::nnls_descent;

    /// A lobe the data barely sees (its Gram diagonal 1e-40 of the others', as for a lobe whose
    /// samples all lie near the cutoff): `r / diag` would give it an amplitude of ~1e20. The
    /// descent leaves it where it was, and bounds every amplitude by `hi`.
    #[test]
    fn a_column_the_data_barely_sees_keeps_its_amplitude() {
        let gram = [1.0, 1e-20, 1e-20, 1e-40];
        let rhs = [1.0, 1e-20 * 0.5 + 1e-21];
        let mut c = [0.0, 0.3];
        nnls_descent(&gram, &rhs, &mut c, f64::INFINITY, 100, 1e-14, 1e-12);
        assert!((c[0] - 1.0).abs() < 1e-12, "{c:?}");
        assert_eq!(c[1], 0.3, "{c:?}");
        // The bound: the unconstrained answer 4 is held at 2.
        let mut c = [0.0];
        nnls_descent(&[1.0], &[4.0], &mut c, 2.0, 100, 1e-14, 1e-12);
        assert_eq!(c, [2.0]);
        // Without the bound, a plain non-negative least squares.
        let mut c = [0.0, 0.0];
        nnls_descent(
            &[2.0, 1.0, 1.0, 2.0],
            &[3.0, -3.0],
            &mut c,
            f64::INFINITY,
            200,
            1e-15,
            1e-12,
        );
        assert!((c[0] - 1.5).abs() < 1e-9 && c[1] == 0.0, "{c:?}");
    }
}
