//! The whole state of a simulation as one checksummed byte image, saved
//! and restored bit for bit in memory (checkpoint files are written in
//! pieces: [`super::pieces`]).

use serde::{Deserialize, Serialize};

use super::{Simulation, StepParams};
use crate::{checkpoint, Elements, Ledger, VerletList};

#[derive(Serialize, Deserialize)]
struct Snapshot {
    elements: Elements,
    params: StepParams,
    neighbours: VerletList,
    ledger: Ledger,
    step: u64,
    phase: u32,
    pair_energy: crate::exact::ExactEnergies,
    last_break: Option<u64>,
    initialized: bool,
    ledger_started: bool,
    bond_states: Vec<Vec<u8>>,
    user: Vec<u8>,
}

impl Simulation {
    /// The full state (and the caller's `user` bytes) as a checksummed
    /// byte image, such as a run forked in memory restores.
    /// When decomposed, it is the whole run's, from the view that
    /// [`Simulation::sync_view`] gathered at this step (call it first, on
    /// every rank), and the same bytes on every rank.
    pub fn state_bytes(&self, user: &[u8]) -> Result<Vec<u8>, String> {
        let (elements, ref_pos, bonds) = if self.domain.is_some() {
            let v = self.view.as_deref().filter(|v| v.ids.is_none() && v.step == self.step);
            let v = v.ok_or("a decomposed run's state is saved after Simulation::sync_view at the same step")?;
            (&v.elements, &v.ref_pos[..], v.bonds.as_deref().unwrap_or(&[]))
        } else {
            (&self.elements, self.neighbours.reference_positions(), &self.bonds[..])
        };
        let bond_states = bonds.iter().map(|b| b.save_state()).collect::<Result<Vec<_>, _>>()?;
        // The list itself is made again from the reference positions at
        // restore (a rank's list holds only its own pairs).
        let mut neighbours = VerletList::new(self.neighbours.cutoff, self.neighbours.skin);
        neighbours.builds = self.neighbours.builds;
        *neighbours.reference_positions_mut() = ref_pos.to_vec();
        let snap = Snapshot {
            elements: elements.clone(),
            params: self.params.clone(),
            neighbours,
            ledger: self.ledger.clone(),
            step: self.step,
            phase: self.phase,
            pair_energy: self.pair_energy,
            last_break: self.last_break,
            initialized: self.initialized,
            ledger_started: self.ledger_started,
            bond_states,
            user: user.to_vec(),
        };
        let payload = bincode::serde::encode_to_vec(&snap, bincode::config::standard()).map_err(|e| e.to_string())?;
        Ok(checkpoint::wrap(&payload))
    }

    /// Restores an image made by [`Simulation::state_bytes`] into a
    /// simulation built with the same laws and bond lists (law parameters
    /// are not in the image: they stay the ones built); returns the user bytes.
    pub fn restore_bytes(&mut self, bytes: &[u8]) -> Result<Vec<u8>, String> {
        let payload = checkpoint::unwrap(bytes)?;
        let (snap, _): (Snapshot, usize) =
            bincode::serde::decode_from_slice(payload, bincode::config::standard()).map_err(|e| e.to_string())?;
        if snap.bond_states.len() != self.bonds.len() {
            return Err(format!("{} bond lists saved, model has {}", snap.bond_states.len(), self.bonds.len()));
        }
        for (b, s) in self.bonds.iter_mut().zip(&snap.bond_states) {
            b.load_state(s)?;
        }
        self.elements = snap.elements;
        self.params = snap.params;
        self.neighbours = snap.neighbours;
        self.ledger = snap.ledger;
        self.step = snap.step;
        self.phase = snap.phase;
        self.pair_energy = snap.pair_energy;
        self.last_break = snap.last_break;
        self.initialized = snap.initialized;
        self.ledger_started = snap.ledger_started;
        self.domain = None;
        self.view = None;
        self.relist();
        Ok(snap.user)
    }
}
