//! What a rank reads of a decomposed run beyond its own part: views
//! gathered from every rank for a frame, a checkpoint or a sample.

use super::{BondSetId, Simulation};
use crate::domain::{unpack_elements, Unpacker};
use crate::interaction::{BondLaw, BondList, BondSet};
use crate::{Elements, Vec3};

/// Which collective gathered a view: every rank makes the same calls, so
/// every rank can tell from it alone whether a repeated call is needed.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Gather {
    /// [`Simulation::sync_view`].
    All,
    /// [`Simulation::sync_elements`] of these ids.
    Elements(Vec<u32>),
    /// [`Simulation::sync_view_at`] this root and these ids.
    AtRoot(usize, Vec<u32>),
}

impl Gather {
    /// Whether every rank's view from this call holds the elements `want`
    /// (ascending): the same answer on every rank, as it reads the call
    /// alone, not what this rank received.
    pub(crate) fn covers(&self, want: &[u32]) -> bool {
        match self {
            Gather::All => true,
            Gather::Elements(ids) | Gather::AtRoot(_, ids) => want.iter().all(|g| ids.binary_search(g).is_ok()),
        }
    }
}

/// Elements (and, for a whole view, bonds) gathered from every rank at one step.
pub(crate) struct Gathered {
    /// The call that gathered it.
    pub(crate) origin: Gather,
    /// Global ids of the elements held, ascending; None: every element, at its global id.
    pub(crate) ids: Option<Vec<u32>>,
    pub(crate) elements: Elements,
    /// Positions at the last rebuild, Å (empty when the list is not built).
    pub(crate) ref_pos: Vec<Vec3>,
    pub(crate) bonds: Option<Vec<Box<dyn BondSet>>>,
    /// Step it was gathered at.
    pub(crate) step: u64,
}

impl Gathered {
    /// Reads a count of element records (global id, full record and, with
    /// `with_ref`, reference position) into the places `at` gives.
    pub(crate) fn read_elements(&mut self, u: &mut Unpacker, at: impl Fn(u32) -> Option<usize>, with_ref: bool) {
        let place = |g| at(g).expect("a gathered element has a place in the view");
        unpack_elements(u, &mut self.elements, &mut self.ref_pos, place, with_ref);
    }
}

/// The elements and bonds of a run as a rank reads them: its whole state
/// when not decomposed; when decomposed, what the last
/// [`Simulation::sync_view`] (everything) or [`Simulation::sync_elements`]
/// (listed elements, no bonds) gathered at this step.
pub struct View<'a> {
    /// The elements held, at [`View::index`] of their global id.
    pub elements: &'a Elements,
    ids: Option<&'a [u32]>,
    bonds: Option<&'a [Box<dyn BondSet>]>,
}

impl<'a> View<'a> {
    /// Index in [`View::elements`] of global element `g`, if held.
    pub fn get(&self, g: usize) -> Option<usize> {
        match self.ids {
            None => (g < self.elements.len()).then_some(g),
            Some(ids) => ids.binary_search(&(g as u32)).ok(),
        }
    }

    /// Index in [`View::elements`] of global element `g`.
    ///
    /// # Panics
    /// If the view does not hold `g` (it was not among the ids gathered).
    pub fn index(&self, g: usize) -> usize {
        self.get(g).unwrap_or_else(|| panic!("element {g} was not gathered into this view"))
    }

    /// Whether the view holds every element at its global id.
    pub fn is_whole(&self) -> bool {
        self.ids.is_none()
    }

    fn all_bonds(&self) -> &'a [Box<dyn BondSet>] {
        self.bonds.expect("bonds are read from a whole view (Simulation::sync_view)")
    }

    /// Bond list `k` of the whole run, whatever its law.
    ///
    /// # Panics
    /// On a view of listed elements, which holds no bonds.
    pub fn bond_set(&self, k: impl Into<usize>) -> &'a dyn BondSet {
        self.all_bonds()[k.into()].as_ref()
    }

    /// The bond list behind `id` in the whole run, with its law's type.
    ///
    /// # Panics
    /// On a view of listed elements, or a handle of another simulation.
    pub fn bonds<L: BondLaw + 'static>(&self, id: BondSetId<L>) -> &'a BondList<L> {
        self.all_bonds()[usize::from(id)].as_any().downcast_ref().expect("a bond-set handle from this simulation")
    }
}

impl Simulation {
    /// What this rank reads of the run (see [`View`]).
    ///
    /// # Panics
    /// When decomposed, if neither [`Simulation::sync_view`] nor
    /// [`Simulation::sync_elements`] was called at this step.
    pub fn view(&self) -> View<'_> {
        if self.domain.is_none() {
            return View { elements: &self.elements, ids: None, bonds: Some(&self.bonds) };
        }
        match self.view.as_deref() {
            Some(v) if v.step == self.step => {
                View { elements: &v.elements, ids: v.ids.as_deref(), bonds: v.bonds.as_deref() }
            }
            _ => panic!("a decomposed run is read after Simulation::sync_view or sync_elements at the same step"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Gather;

    #[test]
    fn a_gather_covers_the_ids_every_rank_received() {
        assert!(Gather::All.covers(&[0, 7, 1_000_000]));
        assert!(Gather::Elements(vec![1, 3, 5]).covers(&[3, 5]));
        assert!(!Gather::Elements(vec![1, 3, 5]).covers(&[2]));
        // The root holds everything, the other ranks only the ids: only those count.
        assert!(Gather::AtRoot(0, vec![4, 9]).covers(&[9]));
        assert!(!Gather::AtRoot(0, vec![4, 9]).covers(&[4, 5]));
    }
}
