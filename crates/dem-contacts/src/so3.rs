//! Rotation-vector helpers for total-strain bond measures.

use dem_core::{Mat3, Quat, Vec3};

/// Skew matrix \[v\]× with \[v\]× u = v × u.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation vector θ (rad) of a unit quaternion, angle in [0, π].
///
/// Below 0.02 rad it uses the series θ = (2/w)(1 − u²/3 + u⁴/5 − u⁶/7 + u⁸/9)·v,
/// u = |v|/w (the next term is below 1e-19 relative), else atan2.
#[inline]
pub fn log(q: &Quat) -> Vec3 {
    let q = q.quaternion();
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s2 = v.norm_squared();
    if s2 < 1e-4 * w * w {
        let u2 = s2 / (w * w);
        v * (2.0 / w * (1.0 - u2 * (1.0 / 3.0 - u2 * (0.2 - u2 * (1.0 / 7.0 - u2 / 9.0)))))
    } else {
        let s = s2.sqrt();
        v * (2.0 * s.atan2(w) / s)
    }
}

/// Transpose of the inverse left Jacobian of SO(3) at θ:
/// d log(exp(ψ) Q) = J_l⁻¹(θ) ψ, so ∂U/∂ψ = J_l⁻ᵀ ∂U/∂θ.
pub fn inv_left_jacobian_t(theta: &Vec3) -> Mat3 {
    let k = skew(theta);
    Mat3::identity() + k * 0.5 + k * k * jacobian_coefficient(theta.norm_squared())
}

/// J_l⁻ᵀ(θ) applied to `x`, without forming the matrix: x + ½θ×x + c θ×(θ×x).
#[inline]
pub fn inv_left_jacobian_t_mul(theta: &Vec3, x: &Vec3) -> Vec3 {
    let tx = theta.cross(x);
    x + tx * 0.5 + theta.cross(&tx) * jacobian_coefficient(theta.norm_squared())
}

/// 1/θ² − (1 + cos θ)/(2θ sin θ); series 1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600 below 0.02 rad.
#[inline]
fn jacobian_coefficient(t2: f64) -> f64 {
    if t2 < 4e-4 {
        1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 / 1_209_600.0))
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_difference() {
        for theta in [
            Vec3::new(0.3, -0.2, 0.5),
            Vec3::new(1e-5, 2e-5, 0.0),
            Vec3::new(2.0, 1.0, -0.5),
            Vec3::new(0.011, -0.004, 0.003),
        ] {
            let q = Quat::from_scaled_axis(theta);
            let jt = inv_left_jacobian_t(&theta);
            let h = 1e-6;
            for a in 0..3 {
                let mut e = Vec3::zeros();
                e[a] = h;
                let d = (log(&(Quat::from_scaled_axis(e) * q)) - log(&(Quat::from_scaled_axis(-e) * q))) / (2.0 * h);
                // Column a of J_l⁻¹ is row a of J_l⁻ᵀ.
                let col = jt.row(a).transpose();
                assert!((d - col).norm() < 1e-7, "{d} vs {col}");
            }
            assert!(
                (jt * Vec3::new(0.3, 0.1, -0.2) - inv_left_jacobian_t_mul(&theta, &Vec3::new(0.3, 0.1, -0.2))).norm()
                    < 1e-15
            );
        }
    }

    #[test]
    fn series_branches_match_the_exact_forms() {
        // Both sides of each switch agree to round-off.
        for a in [0.019999, 0.020001, 1e-3, 0.5] {
            let th = Vec3::new(0.6, -0.48, 0.64) * a;
            let q = Quat::from_scaled_axis(th);
            assert!((log(&q) - th).norm() < 1e-15 * (1.0 + a), "angle {a}");
            let t2: f64 = th.norm_squared();
            let t = t2.sqrt();
            let exact = 1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin());
            assert!((jacobian_coefficient(t2) - exact).abs() < 1e-9, "angle {a}");
        }
    }
}
