//! The 2×2 tensor the laws and the observers compute with (H = ∇u, P, F): [`Mat2`].

use std::ops::{Add, Mul, Sub};

/// A 2×2 tensor, row-major: `xy` is row x, column y (H_xy = ∂u_x/∂X_y).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Mat2 {
    pub xx: f64,
    pub xy: f64,
    pub yx: f64,
    pub yy: f64,
}

impl Mat2 {
    pub const ZERO: Mat2 = Mat2::new(0.0, 0.0, 0.0, 0.0);
    pub const IDENTITY: Mat2 = Mat2::new(1.0, 0.0, 0.0, 1.0);

    #[inline]
    pub const fn new(xx: f64, xy: f64, yx: f64, yy: f64) -> Self {
        Mat2 { xx, xy, yx, yy }
    }
    #[inline]
    pub fn trace(self) -> f64 {
        self.xx + self.yy
    }
    #[inline]
    pub fn det(self) -> f64 {
        self.xx * self.yy - self.xy * self.yx
    }
    #[inline]
    pub fn transpose(self) -> Self {
        Mat2::new(self.xx, self.yx, self.xy, self.yy)
    }
    /// The contraction A:B = Σ A_ij B_ij.
    #[inline]
    pub fn ddot(self, o: Mat2) -> f64 {
        self.xx * o.xx + self.xy * o.xy + self.yx * o.yx + self.yy * o.yy
    }
    /// Frobenius norm ‖A‖.
    #[inline]
    pub fn norm(self) -> f64 {
        self.ddot(self).sqrt()
    }
    #[inline]
    pub fn matmul(self, o: Mat2) -> Mat2 {
        Mat2::new(
            self.xx * o.xx + self.xy * o.yx,
            self.xx * o.xy + self.xy * o.yy,
            self.yx * o.xx + self.yy * o.yx,
            self.yx * o.xy + self.yy * o.yy,
        )
    }
    /// The cofactor matrix, det(A)·A⁻ᵀ (defined for singular A too).
    #[inline]
    pub fn cofactor(self) -> Mat2 {
        Mat2::new(self.yy, -self.yx, -self.xy, self.xx)
    }
    #[inline]
    pub fn symmetric_part(self) -> Mat2 {
        let s = 0.5 * (self.xy + self.yx);
        Mat2::new(self.xx, s, s, self.yy)
    }
}

impl Add for Mat2 {
    type Output = Mat2;
    #[inline]
    fn add(self, o: Mat2) -> Mat2 {
        Mat2::new(
            self.xx + o.xx,
            self.xy + o.xy,
            self.yx + o.yx,
            self.yy + o.yy,
        )
    }
}

impl Sub for Mat2 {
    type Output = Mat2;
    #[inline]
    fn sub(self, o: Mat2) -> Mat2 {
        Mat2::new(
            self.xx - o.xx,
            self.xy - o.xy,
            self.yx - o.yx,
            self.yy - o.yy,
        )
    }
}

impl Mul<f64> for Mat2 {
    type Output = Mat2;
    #[inline]
    fn mul(self, s: f64) -> Mat2 {
        Mat2::new(self.xx * s, self.xy * s, self.yx * s, self.yy * s)
    }
}
