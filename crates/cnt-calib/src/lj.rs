//! Atomistic intertube van der Waals by direct summation of a 12-6
//! Lennard-Jones potential between the atoms of two tubes.

use dem_core::{Mat3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::TubeGeometry;
use crate::CalibError;

/// 12-6 Lennard-Jones parameters of the C–C intertube interaction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LjParams {
    /// Well depth ε, eV.
    pub eps_ev: f64,
    /// Zero crossing σ, Å.
    pub sigma_a: f64,
    /// Atom–atom cutoff, Å (no shift; chosen so the tail is negligible).
    pub cutoff_a: f64,
}

impl Default for LjParams {
    /// AIREBO's C–C LJ: ε = 2.84 meV, σ = 3.40 Å; cutoff 50 Å (the tube–tube
    /// energy then changes by < 0.1 % when the cutoff grows to 80 Å).
    fn default() -> Self {
        Self { eps_ev: 2.84e-3, sigma_a: 3.40, cutoff_a: 50.0 }
    }
}

impl LjParams {
    /// Checks ranges; names the flag of a bad value.
    pub fn validate(&self) -> Result<(), CalibError> {
        if !(self.eps_ev > 0.0 && self.eps_ev.is_finite()) {
            return Err(CalibError::input("--lj-eps", format!("ε = {} meV; must be > 0", self.eps_ev * 1e3)));
        }
        if !(self.sigma_a > 0.0 && self.sigma_a.is_finite()) {
            return Err(CalibError::input("--lj-sigma", format!("σ = {} Å; must be > 0", self.sigma_a)));
        }
        if self.cutoff_a.is_nan() || self.cutoff_a <= 2.0 * self.sigma_a {
            return Err(CalibError::input("--lj-cutoff", format!("{} Å; must exceed 2σ", self.cutoff_a)));
        }
        Ok(())
    }

    /// Pair energy at squared distance r² (Å²), eV; 0 beyond the cutoff.
    #[inline]
    pub fn energy_r2(&self, r2: f64) -> f64 {
        if r2 >= self.cutoff_a * self.cutoff_a {
            return 0.0;
        }
        let s6 = (self.sigma_a * self.sigma_a / r2).powi(3);
        4.0 * self.eps_ev * (s6 * s6 - s6)
    }
}

/// Sum of LJ energies between two atom sets, eV (parallel over the first set).
pub fn pair_sum(lj: &LjParams, a: &[Vec3], b: &[Vec3]) -> f64 {
    let partial: Vec<f64> = a
        .par_chunks(64)
        .map(|ch| ch.iter().map(|p| b.iter().map(|q| lj.energy_r2((p - q).norm_squared())).sum::<f64>()).sum())
        .collect();
    partial.iter().sum()
}

/// A segment–segment configuration: B's centre at (offset, distance, 0)
/// from A's, B's axis turned by the crossing angle about the centre line (y).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentConfig {
    /// Centre distance perpendicular to A's axis, Å.
    pub distance_a: f64,
    /// Axial offset along A's axis, Å.
    pub offset_a: f64,
    /// Crossing angle γ, rad.
    pub crossing_rad: f64,
}

impl SegmentConfig {
    /// B's centre relative to A's, Å.
    pub fn centre(&self) -> Vec3 {
        Vec3::new(self.offset_a, self.distance_a, 0.0)
    }
    /// B's axis direction.
    pub fn axis_b(&self) -> Vec3 {
        Vec3::new(self.crossing_rad.cos(), 0.0, -self.crossing_rad.sin())
    }
}

fn rot_x(a: f64) -> Mat3 {
    Mat3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos())
}

fn rot_y(a: f64) -> Mat3 {
    Mat3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos())
}

/// The atoms of one segment of length `length_a` centred at the origin.
pub fn segment_atoms(tube: &TubeGeometry, length_a: f64) -> Vec<Vec3> {
    tube.atoms_in(-length_a / 2.0, length_a / 2.0)
}

/// Atomistic segment–segment energy (eV), averaged over `phases` rotations
/// of B about its own axis within one rotational period of the tube.
pub fn segment_energy(lj: &LjParams, tube: &TubeGeometry, length_a: f64, cfg: &SegmentConfig, phases: usize) -> f64 {
    let a = segment_atoms(tube, length_a);
    let sym = std::f64::consts::TAU / tube.rotational_symmetry() as f64;
    let rot = rot_y(cfg.crossing_rad);
    let c = cfg.centre();
    let n = phases.max(1);
    (0..n)
        .map(|k| {
            let spin = rot_x(sym * k as f64 / n as f64);
            let b: Vec<Vec3> = a.iter().map(|p| rot * (spin * p) + c).collect();
            pair_sum(lj, &a, &b)
        })
        .sum::<f64>()
        / n as f64
}

/// Atomistic energy (eV) of one segment B, placed and turned as `cfg`
/// says (axial offset = its registry along the tube, crossing = its tilt),
/// beside an infinite straight tube A along x through the origin, B turned
/// by `spin_rad` about its own axis: the segment against every atom of A
/// within the cutoff.
pub fn segment_tube_energy(
    lj: &LjParams,
    tube: &TubeGeometry,
    length_a: f64,
    cfg: &SegmentConfig,
    spin_rad: f64,
) -> f64 {
    let seg = segment_atoms(tube, length_a);
    let (rot, spin, c) = (rot_y(cfg.crossing_rad), rot_x(spin_rad), cfg.centre());
    let b: Vec<Vec3> = seg.iter().map(|p| rot * (spin * p) + c).collect();
    let reach = lj.cutoff_a + length_a / 2.0 + 1.0;
    let a = tube.atoms_in(cfg.offset_a - reach, cfg.offset_a + reach);
    pair_sum(lj, &b, &a)
}

/// Energy per length (eV/Å) of two infinite parallel tubes at centre
/// distance `d_a`, B turned by `spin_rad` about its axis and shifted along it
/// by `shift_a`: one period of A against every atom of B within the cutoff.
pub fn tube_tube_energy_at(lj: &LjParams, tube: &TubeGeometry, d_a: f64, spin_rad: f64, shift_a: f64) -> f64 {
    let a = tube.period_atoms();
    let reach = lj.cutoff_a + 1.0;
    let spin = rot_x(spin_rad);
    let off = Vec3::new(shift_a, d_a, 0.0);
    let b: Vec<Vec3> = tube.atoms_in(-reach, tube.period_a + reach).iter().map(|p| spin * p + off).collect();
    pair_sum(lj, &a, &b) / tube.period_a
}

/// [`tube_tube_energy_at`] averaged over `phases` rotations of B within one
/// rotational period and two axial registries (0 and half a period), eV/Å.
pub fn tube_tube_energy(lj: &LjParams, tube: &TubeGeometry, d_a: f64, phases: usize) -> f64 {
    let sym = std::f64::consts::TAU / tube.rotational_symmetry() as f64;
    let n = phases.max(1);
    let mut total = 0.0;
    for k in 0..n {
        for shift in [0.0, 0.5] {
            total += tube_tube_energy_at(lj, tube, d_a, sym * k as f64 / n as f64, shift * tube.period_a);
        }
    }
    total / (2 * n) as f64
}

/// Smeared-continuum limit (Girifalco): energy per length (eV/Å) of two
/// parallel cylinders of radius R and surface density ν (atoms/Å²) at
/// distance d, integrating LJ along the axes analytically
/// (∫r⁻¹² dz = 63π/(256ρ¹¹), ∫r⁻⁶ dz = 3π/(8ρ⁵)) and over both circles by
/// the midpoint rule with `nq` points each.
pub fn continuum_tube_tube(lj: &LjParams, radius_a: f64, nu_per_a2: f64, d_a: f64, nq: usize) -> f64 {
    let h = std::f64::consts::TAU / nq as f64;
    let s6 = lj.sigma_a.powi(6);
    let sum: f64 = (0..nq)
        .into_par_iter()
        .map(|i| {
            let p1 = (i as f64 + 0.5) * h;
            let (y1, z1) = (radius_a * p1.cos(), radius_a * p1.sin());
            (0..nq)
                .map(|j| {
                    let p2 = (j as f64 + 0.5) * h;
                    let (y2, z2) = (d_a + radius_a * p2.cos(), radius_a * p2.sin());
                    let rho2 = (y2 - y1).powi(2) + (z2 - z1).powi(2);
                    let rho = rho2.sqrt();
                    let rho5 = rho2 * rho2 * rho;
                    let rho11 = rho5 * rho5 * rho;
                    4.0 * lj.eps_ev
                        * (s6 * s6 * 63.0 * std::f64::consts::PI / 256.0 / rho11
                            - s6 * 3.0 * std::f64::consts::PI / 8.0 / rho5)
                })
                .sum::<f64>()
        })
        .sum();
    let ds = radius_a * h;
    nu_per_a2 * nu_per_a2 * sum * ds * ds
}

/// Minimises f on [lo, hi] by golden section (f unimodal there); returns (x, f(x)).
pub fn golden_min(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64, tol: f64) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    while hi - lo > tol {
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - g * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + g * (hi - lo);
            fb = f(b);
        }
    }
    let x = 0.5 * (lo + hi);
    (x, f(x))
}
