//! Small force laws for testing the core (not CNT physics).
#![allow(dead_code, missing_docs)]

use dem_core::{BondLaw, ElementInit, Elements, Energies, PairForces, PairLaw, PairOut, Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Central spring U = k/2 (|r| − r0)², energy slot `slot`.
#[derive(Clone)]
pub struct Spring {
    pub k: f64,
    pub slot: usize,
}

impl BondLaw for Spring {
    type State = f64; // rest length, Å
    fn eval(&self, el: &Elements, i: usize, j: usize, r0: &f64, e: &mut Energies) -> (PairOut, bool) {
        let d = el.pos[j] - el.pos[i];
        let r = d.norm();
        let s = r - r0;
        e[self.slot] += 0.5 * self.k * s * s;
        let f = d / r * (self.k * s); // force on i
        (PairOut { cons: PairForces { force_i: f, force_j: -f, ..PairForces::ZERO }, ..PairOut::ZERO }, false)
    }
}

/// A spring like [`Spring`] that breaks once stretched beyond its rest
/// length by more than `snap` Å.
#[derive(Clone)]
pub struct Fuse {
    pub k: f64,
    pub snap: f64,
    pub slot: usize,
}

impl BondLaw for Fuse {
    type State = f64; // rest length, Å
    fn eval(&self, el: &Elements, i: usize, j: usize, r0: &f64, e: &mut Energies) -> (PairOut, bool) {
        let (out, _) = Spring { k: self.k, slot: self.slot }.eval(el, i, j, r0, e);
        (out, (el.pos[j] - el.pos[i]).norm() - r0 > self.snap)
    }
}

/// Smooth orientation-dependent pair law with torques:
/// U = w(r)[ε((a/r)⁸ − 2(a/r)⁴) − κ (b_i·b_j)²], w = (1 − r²/rc²)², a = 2.7,
/// plus viscous c(v_j − v_i) on centre velocities.
pub struct Aligning {
    pub eps: f64,
    pub kappa: f64,
    pub rc: f64,
    pub c_visc: f64,
    pub slot: usize,
}

impl PairLaw for Aligning {
    fn is_candidate(&self, _el: &Elements, _i: usize, _j: usize) -> bool {
        true
    }
    fn cutoff_a(&self) -> f64 {
        self.rc
    }
    fn eval(&self, el: &Elements, i: usize, j: usize, e: &mut Energies, out: &mut PairOut) {
        let d = el.pos[j] - el.pos[i];
        let r = d.norm();
        if r >= self.rc {
            return;
        }
        let a = 2.7;
        let u = 1.0 - r * r / (self.rc * self.rc);
        let w = u * u;
        let dw = -4.0 * r / (self.rc * self.rc) * u;
        let s4 = (a / r).powi(4);
        let phi = self.eps * (s4 * s4 - 2.0 * s4);
        let dphi = self.eps * (-8.0 * s4 * s4 + 8.0 * s4) / r;
        let bi = el.orient[i] * Vec3::x();
        let bj = el.orient[j] * Vec3::x();
        let c = bi.dot(&bj);
        let g = phi - self.kappa * c * c;
        e[self.slot] += w * g;
        let du_dr = dphi * w + g * dw;
        let fj = -d / r * du_dr;
        let ti = bi.cross(&bj) * (2.0 * self.kappa * w * c);
        let diss_f = (el.vel[j] - el.vel[i]) * self.c_visc; // on i
        *out = PairOut {
            cons: PairForces { force_i: -fj, force_j: fj, torque_i: ti, torque_j: -ti },
            diss: PairForces { force_i: diss_f, force_j: -diss_f, ..PairForces::ZERO },
        };
    }
}

pub fn random_quat(rng: &mut ChaCha8Rng) -> Quat {
    Quat::from_euler_angles(rng.gen::<f64>() * 6.3, rng.gen::<f64>() * 3.1 - 1.55, rng.gen::<f64>() * 6.3)
}

/// `n` elements on a jittered cubic lattice of spacing `a` with random
/// orientations and small random velocities.
pub fn random_elements(n: usize, a: f64, seed: u64) -> Elements {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let side = (n as f64).cbrt().ceil() as usize;
    let mut el = Elements::new();
    for k in 0..n {
        let (x, y, z) = (k % side, (k / side) % side, k / (side * side));
        let p = Vec3::new(x as f64, y as f64, z as f64) * a
            + Vec3::new(rng.gen::<f64>(), rng.gen::<f64>(), rng.gen::<f64>()) * (0.1 * a);
        let i = el.push(ElementInit {
            pos: p,
            orient: random_quat(&mut rng),
            mass: 1.0 + rng.gen::<f64>(),
            inertia: Vec3::new(2.0, 1.0, 1.5),
            group: k as u32,
        });
        el.vel[i] = Vec3::new(rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5) * 0.01;
        el.omega[i] = Vec3::new(rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5, rng.gen::<f64>() - 0.5) * 0.01;
    }
    el
}
