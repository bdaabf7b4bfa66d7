//! Rotation-vector helpers for total-strain bond measures.

use dem_core::{Mat3, Quat, Vec3};

/// Skew matrix [v]× with [v]× u = v × u.
#[inline]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation vector θ (rad) of a unit quaternion, angle in [0, π].
#[inline]
pub fn log(q: &Quat) -> Vec3 {
    q.scaled_axis()
}

/// Transpose of the inverse left Jacobian of SO(3) at θ:
/// d log(exp(ψ) Q) = J_l⁻¹(θ) ψ, so ∂U/∂ψ = J_l⁻ᵀ ∂U/∂θ.
pub fn inv_left_jacobian_t(theta: &Vec3) -> Mat3 {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    // Coefficient of [θ]×²: 1/θ² − (1 + cos θ)/(2θ sin θ); series below 1e-3 rad.
    let c = if t < 1e-3 { 1.0 / 12.0 + t2 / 720.0 } else { 1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin()) };
    let k = skew(theta);
    Mat3::identity() + k * 0.5 + k * k * c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_difference() {
        for theta in [Vec3::new(0.3, -0.2, 0.5), Vec3::new(1e-5, 2e-5, 0.0), Vec3::new(2.0, 1.0, -0.5)] {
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
        }
    }
}
