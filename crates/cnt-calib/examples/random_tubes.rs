//! 20 short (10,10) tubes, 3 segments each, in random directions in a box
//! of 50 Å cells, free under the published vdW set and its dashpot for 2 ps;
//! written as VTK frames (cylinders and bonds) for ParaView. No outside
//! force acts: the total momentum stays zero to round-off, and the energy
//! ledger balances (K + U lost = dissipated) to 5e-3 of the energy that
//! flowed (velocity Verlet's O(Δt²) error at the file's 40 fs).
//! `cargo run --release -p cnt-calib --example random_tubes -- [FOLDER]`
use cnt_calib::model::{bond_chain, straight_tube};
use cnt_calib::{ModelParams, VdwSet};
use dem_contacts::{different_groups, ModeSlots};
use dem_core::{vtk, BondList, Elements, Simulation, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = ModelParams::paper_defaults();
    let mut seed = 0x2545_f491_4f6c_dd1d_u64; // xorshift: the same tubes on every run
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut el = Elements::new();
    for t in 0..20u32 {
        let cell = Vec3::new(f64::from(t % 3), f64::from(t / 3 % 3), f64::from(t / 9)) * 50.0;
        let dir = Vec3::new(uniform(), uniform(), uniform()).normalize();
        let start = cell - dir * p.segment.length_a; // the middle segment at the cell's centre
        straight_tube(&p, start, dir, 3, t).into_iter().for_each(|e| _ = el.push(e));
    }
    let law = p.vdw_law(VdwSet::Paper)?;
    let mut sim = Simulation::new(el, dem_core::StepParams { local_damping: 0.0, ..p.step_params(&law) });
    let slot = sim.add_energy_category("vdw");
    sim.set_pair_law(Box::new(p.pair_law(VdwSet::Paper, slot, different_groups)?))?;
    let mut bonds = BondList::new("tubes", p.parallel_bond_law(ModeSlots::all(sim.add_energy_category("bonds"))));
    for t in 0..20 {
        bond_chain(&mut bonds, &sim.elements, &[3 * t, 3 * t + 1, 3 * t + 2]);
    }
    sim.add_bond_set(bonds);
    sim.refresh();
    println!("start: vdW {:.3} eV", sim.ledger.potential_of("vdw"));
    sim.run((2000.0 / sim.params().dt_fs).round() as u64)?; // 2 ps
    let out = std::env::args().nth(1).map_or_else(|| std::env::temp_dir().join("cntdem-random-tubes"), Into::into);
    std::fs::create_dir_all(&out)?;
    let time_ps = sim.step as f64 * sim.params().dt_fs * 1e-3;
    let frame = vtk::elements_frame(&sim, p.segment.length_a, p.segment.radius_a, time_ps);
    dem_core::io::atomic_write(&out.join("tubes.vtp"), frame.to_vtp().as_bytes())?;
    dem_core::io::atomic_write(&out.join("bonds.vtp"), vtk::bonds_frame(&sim, time_ps).to_vtp().as_bytes())?;
    let el = &sim.elements;
    let momentum: Vec3 = (0..el.len()).map(|i| el.vel[i] * el.mass[i]).sum();
    let scale: f64 = (0..el.len()).map(|i| el.vel[i].norm() * el.mass[i]).sum();
    let (balance, vdw, lost) =
        (sim.ledger.relative_balance_error(), sim.ledger.potential_of("vdw"), sim.ledger.dissipated_total());
    println!("{} elements, {time_ps} ps: vdW {vdw:.3} eV, dissipated {lost:.3e} eV", el.len());
    let (m, dir) = (momentum.norm() / scale, out.display());
    println!("|momentum| {m:.2e} of Σ m|v|, energy balance {balance:.1e}; frames in {dir}");
    assert!(momentum.norm() < 1e-12 * scale && balance < 5e-3, "momentum {momentum:?}, balance {balance}");
    Ok(())
}
