//! The symmetric 2×2 matrices of `fast`'s slope space (GLSL: `asg_fast_sym_<op>` on a `vec3`
//! `(a, b, c)`).

/// A symmetric 2×2 matrix `[a, b; b, c]`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sym {
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) c: f64,
}

impl Sym {
    pub(super) fn det(&self) -> f64 {
        self.a * self.c - self.b * self.b
    }
    pub(super) fn inv(&self) -> Sym {
        let d = self.det();
        Sym {
            a: self.c / d,
            b: -self.b / d,
            c: self.a / d,
        }
    }
    pub(super) fn add(&self, o: &Sym) -> Sym {
        Sym {
            a: self.a + o.a,
            b: self.b + o.b,
            c: self.c + o.c,
        }
    }
    pub(super) fn mul(&self, v: [f64; 2]) -> [f64; 2] {
        [self.a * v[0] + self.b * v[1], self.b * v[0] + self.c * v[1]]
    }
    pub(super) fn quad(&self, v: [f64; 2]) -> f64 {
        v[0] * (self.a * v[0] + self.b * v[1]) + v[1] * (self.b * v[0] + self.c * v[1])
    }
    pub(super) fn diag(x: f64, y: f64) -> Sym {
        Sym { a: x, b: 0.0, c: y }
    }
    pub(super) fn scale(&self, k: f64) -> Sym {
        Sym {
            a: k * self.a,
            b: k * self.b,
            c: k * self.c,
        }
    }
}
