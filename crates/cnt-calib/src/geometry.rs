//! Geometry of an (n, m) single-wall tube and of its DEM segments.

use dem_core::units::{AMU, CARBON_MASS_AMU};
use dem_core::Vec3;
use serde::{Deserialize, Serialize};

use crate::CalibError;

/// Chiral indices (n, m).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chirality {
    /// n
    pub n: u32,
    /// m
    pub m: u32,
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Tube geometry from the chirality and the C–C bond length.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeGeometry {
    /// Chirality.
    pub chirality: Chirality,
    /// C–C bond length a_cc, Å.
    pub a_cc_a: f64,
    /// Radius R = a_cc √(3(n² + nm + m²)) / 2π, Å.
    pub radius_a: f64,
    /// Translational period T = √3 |C_h| / d_R, Å.
    pub period_a: f64,
    /// Atoms per period, 4(n² + nm + m²)/d_R.
    pub atoms_per_period: usize,
    /// Atoms per length, 1/Å.
    pub atoms_per_length: f64,
}

impl TubeGeometry {
    /// Order of the tube's rotational symmetry about its axis, gcd(n, m):
    /// a turn by 2π/gcd maps the tube onto itself.
    pub fn rotational_symmetry(&self) -> u32 {
        let (mut a, mut b) = (self.chirality.n, self.chirality.m);
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a.max(1)
    }

    /// Geometry of the (n, m) tube with bond length `a_cc_a` (Å).
    pub fn new(chirality: Chirality, a_cc_a: f64) -> Result<Self, CalibError> {
        let Chirality { n, m } = chirality;
        if n == 0 && m == 0 {
            return Err(CalibError::input("--chirality", "(0,0) is not a tube; give n, m ≥ 0 with n + m > 0"));
        }
        if !(a_cc_a > 0.0 && a_cc_a.is_finite()) {
            return Err(CalibError::input("--acc", format!("a_cc = {a_cc_a} Å; must be > 0")));
        }
        let (nf, mf) = (n as f64, m as f64);
        let a = a_cc_a * 3f64.sqrt();
        let ch = a * (nf * nf + nf * mf + mf * mf).sqrt();
        let d_r = gcd(2 * n + m, 2 * m + n);
        let period = 3f64.sqrt() * ch / d_r as f64;
        let atoms = (4 * (n * n + n * m + m * m) / d_r) as usize;
        Ok(Self {
            chirality,
            a_cc_a,
            radius_a: ch / (2.0 * std::f64::consts::PI),
            period_a: period,
            atoms_per_period: atoms,
            atoms_per_length: atoms as f64 / period,
        })
    }

    /// Atom positions of one translational period, tube axis along x,
    /// axial coordinates in [0, T), Å. Built by rolling the graphene sheet.
    pub fn period_atoms(&self) -> Vec<Vec3> {
        let Chirality { n, m } = self.chirality;
        let (nf, mf) = (n as f64, m as f64);
        let a = self.a_cc_a * 3f64.sqrt();
        // Graphene lattice vectors and the two-atom basis.
        let a1 = [a * 3f64.sqrt() / 2.0, a / 2.0];
        let a2 = [a * 3f64.sqrt() / 2.0, -a / 2.0];
        let basis = [[0.0, 0.0], [(a1[0] + a2[0]) / 3.0, (a1[1] + a2[1]) / 3.0]];
        let ch = [nf * a1[0] + mf * a2[0], nf * a1[1] + mf * a2[1]];
        let ch_len = (ch[0] * ch[0] + ch[1] * ch[1]).sqrt();
        let d_r = gcd(2 * n + m, 2 * m + n) as f64;
        let (t1, t2) = ((2.0 * mf + nf) / d_r, -(2.0 * nf + mf) / d_r);
        let tv = [t1 * a1[0] + t2 * a2[0], t1 * a1[1] + t2 * a2[1]];
        let t_len = (tv[0] * tv[0] + tv[1] * tv[1]).sqrt();
        let (cu, tu) = ([ch[0] / ch_len, ch[1] / ch_len], [tv[0] / t_len, tv[1] / t_len]);
        let span = (n + m) as i64 + (t1.abs() + t2.abs()) as i64 + 2;
        let eps = 1e-9;
        let mut out = Vec::with_capacity(self.atoms_per_period);
        for i in -span..=span {
            for j in -span..=span {
                for b in &basis {
                    let p = [i as f64 * a1[0] + j as f64 * a2[0] + b[0], i as f64 * a1[1] + j as f64 * a2[1] + b[1]];
                    let u = p[0] * cu[0] + p[1] * cu[1];
                    let v = p[0] * tu[0] + p[1] * tu[1];
                    if u >= -eps && u < ch_len - eps && v >= -eps && v < t_len - eps {
                        let phi = 2.0 * std::f64::consts::PI * u / ch_len;
                        out.push(Vec3::new(v.max(0.0), self.radius_a * phi.cos(), self.radius_a * phi.sin()));
                    }
                }
            }
        }
        out
    }

    /// Atoms of the tube with axial coordinate in [x0, x1), Å.
    pub fn atoms_in(&self, x0: f64, x1: f64) -> Vec<Vec3> {
        let cell = self.period_atoms();
        let k0 = (x0 / self.period_a).floor() as i64 - 1;
        let k1 = (x1 / self.period_a).ceil() as i64 + 1;
        let mut out = Vec::new();
        for k in k0..=k1 {
            for p in &cell {
                let q = p + Vec3::new(k as f64 * self.period_a, 0.0, 0.0);
                if q.x >= x0 && q.x < x1 {
                    out.push(q);
                }
            }
        }
        out
    }
}

/// Mass and inertia of one DEM segment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentParams {
    /// Segment length T, Å (default 2R).
    pub length_a: f64,
    /// Tube radius R, Å.
    pub radius_a: f64,
    /// Wall thickness t (graphite interlayer spacing), Å.
    pub wall_a: f64,
    /// Atoms per segment (whole atoms, rounded down as the paper does: 220).
    pub atoms: usize,
    /// Exact atoms per segment (atoms per length × T).
    pub atoms_exact: f64,
    /// Mass, amu.
    pub mass_amu: f64,
    /// Mass, eV·fs²/Å².
    pub mass: f64,
    /// Axial moment m(R1² + R2²)/2 of the hollow cylinder, eV·fs².
    pub inertia_axial: f64,
    /// Transverse moment m[(R1² + R2²)/4 + T²/12], eV·fs².
    pub inertia_transverse: f64,
}

impl SegmentParams {
    /// Segment of length `length_a` (Å; `None` = 2R) of the tube, wall `wall_a` (Å).
    pub fn new(tube: &TubeGeometry, length_a: Option<f64>, wall_a: f64) -> Result<Self, CalibError> {
        let t = length_a.unwrap_or(2.0 * tube.radius_a);
        if !(t > 0.0 && t.is_finite()) {
            return Err(CalibError::input("--segment-length", format!("{t} Å; must be > 0")));
        }
        if !(wall_a > 0.0 && wall_a < 2.0 * tube.radius_a) {
            return Err(CalibError::input(
                "--wall",
                format!("{wall_a} Å; must be in (0, 2R = {:.3} Å)", 2.0 * tube.radius_a),
            ));
        }
        let exact = tube.atoms_per_length * t;
        // Round to the nearest thousandth first so 220.0 from round-off stays 220.
        let atoms = ((exact * 1e3).round() / 1e3).floor() as usize;
        let mass_amu = atoms as f64 * CARBON_MASS_AMU;
        let mass = mass_amu * AMU;
        let (r1, r2) = (tube.radius_a + wall_a / 2.0, tube.radius_a - wall_a / 2.0);
        Ok(Self {
            length_a: t,
            radius_a: tube.radius_a,
            wall_a,
            atoms,
            atoms_exact: exact,
            mass_amu,
            mass,
            inertia_axial: mass * (r1 * r1 + r2 * r2) / 2.0,
            inertia_transverse: mass * ((r1 * r1 + r2 * r2) / 4.0 + t * t / 12.0),
        })
    }

    /// Principal moments (body x = axis), eV·fs².
    pub fn inertia(&self) -> Vec3 {
        Vec3::new(self.inertia_axial, self.inertia_transverse, self.inertia_transverse)
    }
}
