//! Every unit conversion constant of the project lives here.
//!
//! Internal units: length Å, energy eV, time fs, mass eV·fs²/Å².

/// One atomic mass unit in eV·fs²/Å² (1 amu = 1.66053907e-27 kg; exact to
/// the digits given).
pub const AMU: f64 = 103.642_7;
/// One eV/Å³ in GPa.
pub const EV_PER_A3_IN_GPA: f64 = 160.217_662_08;
/// One GPa in eV/Å³.
pub const GPA_IN_EV_PER_A3: f64 = 1.0 / EV_PER_A3_IN_GPA;
/// One eV in J.
pub const EV_IN_J: f64 = 1.602_176_634e-19;
/// One amu in kg.
pub const AMU_IN_KG: f64 = 1.660_539_066_60e-27;
/// One eV·fs²/Å² (internal mass unit) in kg.
pub const MASS_UNIT_IN_KG: f64 = AMU_IN_KG / AMU;
/// One Å/fs in m/s.
pub const A_PER_FS_IN_M_PER_S: f64 = 1.0e5;
/// One eV/Å in nN.
pub const EV_PER_A_IN_NN: f64 = 1.602_176_634;
/// Mass of a carbon atom in amu.
pub const CARBON_MASS_AMU: f64 = 12.011;

/// Converts a stress in eV/Å³ to GPa.
pub fn ev_per_a3_to_gpa(s_ev_per_a3: f64) -> f64 {
    s_ev_per_a3 * EV_PER_A3_IN_GPA
}

/// Converts a stress in GPa to eV/Å³.
pub fn gpa_to_ev_per_a3(s_gpa: f64) -> f64 {
    s_gpa * GPA_IN_EV_PER_A3
}

/// Converts an energy per mass from eV per (eV·fs²/Å²) to kJ/kg.
pub fn ev_per_mass_unit_to_kj_per_kg(e_ev: f64, mass: f64) -> f64 {
    e_ev * EV_IN_J / (mass * MASS_UNIT_IN_KG) / 1.0e3
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gpa_round_trip() {
        assert!((gpa_to_ev_per_a3(ev_per_a3_to_gpa(0.3)) - 0.3).abs() < 1e-15);
        // 1029 GPa is the CNT wall modulus: 6.4225 eV/Å³.
        assert!((gpa_to_ev_per_a3(1029.0) - 6.42253).abs() < 1e-4);
    }

    #[test]
    fn mass_unit_is_consistent() {
        // 1 eV·fs²/Å² = 1.602e-19 J · 1e-30 s² / 1e-20 m² = 1.602e-29 kg.
        assert!((MASS_UNIT_IN_KG / 1.602_176_634e-29 - 1.0).abs() < 1e-6);
    }
}
