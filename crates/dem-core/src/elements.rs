//! Element storage, struct-of-arrays, addressed by plain indices.

use serde::{Deserialize, Serialize};

use crate::{Mat3, Quat, Vec3};

/// Constraint of one degree of freedom (a world axis of translation or of
/// rotation).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub enum Dof {
    /// Moves under the forces.
    #[default]
    Free,
    /// Held at zero velocity.
    Fixed,
    /// Moves at the given velocity: Å/fs for translation, rad/fs for rotation.
    Driven(f64),
}

impl Dof {
    /// The prescribed velocity, or `None` for a free DOF.
    pub fn target(self) -> Option<f64> {
        match self {
            Dof::Free => None,
            Dof::Fixed => Some(0.0),
            Dof::Driven(v) => Some(v),
        }
    }
}

/// Everything needed to create one element.
#[derive(Clone, Debug)]
pub struct ElementInit {
    /// Centre of mass, Å.
    pub pos: Vec3,
    /// Orientation (body to world); the segment axis is body x.
    pub orient: Quat,
    /// Mass, eV·fs²/Å².
    pub mass: f64,
    /// Principal moments of inertia about body x, y, z, eV·fs².
    pub inertia: Vec3,
    /// Group id, the caller's to define: a pair law may use it to leave
    /// pairs of one group out (for example the segments of one chain).
    pub group: u32,
}

/// The state of one element as a force law sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyState {
    /// Centre of mass, Å.
    pub pos: Vec3,
    /// Velocity, Å/fs.
    pub vel: Vec3,
    /// Orientation, body to world.
    pub orient: Quat,
    /// World-frame angular velocity, rad/fs.
    pub omega: Vec3,
}

impl BodyState {
    /// A body at rest at `pos` with orientation `orient`.
    pub fn at_rest(pos: Vec3, orient: Quat) -> Self {
        Self { pos, vel: Vec3::zeros(), orient, omega: Vec3::zeros() }
    }

    /// The body x axis in the world frame (the segment axis), unit length:
    /// the first column of the rotation matrix, computed directly.
    #[inline]
    pub fn axis(&self) -> Vec3 {
        body_x_axis(&self.orient)
    }
}

/// The body x axis of orientation `q` in the world frame, unit length: the
/// first column of its rotation matrix, computed directly.
#[inline]
pub fn body_x_axis(q: &Quat) -> Vec3 {
    let q = q.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    Vec3::new(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y))
}

/// All elements, one array per quantity.
///
/// Angular velocity is stored in the **world** frame (`omega`, rad/fs); the
/// integrator converts to the body frame internally for the Euler equations.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Elements {
    /// Centre of mass, Å.
    pub pos: Vec<Vec3>,
    /// Velocity, Å/fs.
    pub vel: Vec<Vec3>,
    /// Orientation, body to world; segment axis = body x.
    pub orient: Vec<Quat>,
    /// World-frame angular velocity, rad/fs.
    pub omega: Vec<Vec3>,
    /// Resultant conservative + dissipative interaction force, eV/Å.
    pub force: Vec<Vec3>,
    /// Resultant interaction torque (world frame), eV.
    pub torque: Vec<Vec3>,
    /// Part of `force` from dissipative interactions (e.g. viscous), eV/Å.
    pub force_diss: Vec<Vec3>,
    /// Part of `torque` from dissipative interactions, eV.
    pub torque_diss: Vec<Vec3>,
    /// Local-damping force added to `force` at the last evaluation, eV/Å.
    pub force_local: Vec<Vec3>,
    /// With the pair law's conservative part evaluated every n-th step
    /// ([`crate::StepParams::pair_every`] > 1): its force at its last
    /// evaluation, eV/Å (then not in `force`; its dissipative part is).
    pub pair_force: Vec<Vec3>,
    /// The pair law's conservative torque likewise (world frame), eV.
    pub pair_torque: Vec<Vec3>,
    /// Local-damping torque added to `torque` at the last evaluation, eV.
    pub torque_local: Vec<Vec3>,
    /// Mass, eV·fs²/Å².
    pub mass: Vec<f64>,
    /// Principal body-frame moments of inertia, eV·fs².
    pub inertia: Vec<Vec3>,
    /// Applied (external, constant-in-step) force, eV/Å; its work is booked as external work.
    pub applied_force: Vec<Vec3>,
    /// Applied (external) torque, world frame, eV; its work is booked as external work.
    pub applied_torque: Vec<Vec3>,
    /// Constraints of the world x, y, z translation.
    pub trans_dof: Vec<[Dof; 3]>,
    /// Constraints of the world x, y, z rotation.
    pub rot_dof: Vec<[Dof; 3]>,
    /// Mean constraint force over the last step on constrained DOFs, eV/Å
    /// (zero on free DOFs).
    pub reaction_force: Vec<Vec3>,
    /// Mean constraint torque over the last step on constrained DOFs, eV.
    pub reaction_torque: Vec<Vec3>,
    /// A position the caller records for each element, Å, kept with it
    /// (bundle-test: the position at the start of loading, from which slip
    /// is measured); zero until set.
    pub anchor: Vec<Vec3>,
    /// Group id of each element ([`ElementInit::group`]).
    pub group: Vec<u32>,
    /// Tag id (into `tag_names`); 0 is the empty tag.
    pub tag: Vec<u16>,
    /// Names of tags; entry 0 is "".
    pub tag_names: Vec<String>,
}

impl Elements {
    /// An empty set.
    pub fn new() -> Self {
        Self { tag_names: vec![String::new()], ..Default::default() }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no elements.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds an element at rest and returns its index.
    pub fn push(&mut self, e: ElementInit) -> usize {
        if self.tag_names.is_empty() {
            self.tag_names.push(String::new());
        }
        self.pos.push(e.pos);
        self.vel.push(Vec3::zeros());
        self.orient.push(e.orient);
        self.omega.push(Vec3::zeros());
        for v in [
            &mut self.force,
            &mut self.torque,
            &mut self.force_diss,
            &mut self.torque_diss,
            &mut self.force_local,
            &mut self.torque_local,
            &mut self.pair_force,
            &mut self.pair_torque,
            &mut self.reaction_force,
            &mut self.reaction_torque,
            &mut self.applied_force,
            &mut self.applied_torque,
            &mut self.anchor,
        ] {
            v.push(Vec3::zeros());
        }
        self.mass.push(e.mass);
        self.inertia.push(e.inertia);
        self.trans_dof.push([Dof::Free; 3]);
        self.rot_dof.push([Dof::Free; 3]);
        self.group.push(e.group);
        self.tag.push(0);
        self.len() - 1
    }

    /// The elements `from` picks, in its order: `Some(k)` copies element
    /// `k` of this set, `None` leaves a placeholder at rest at the origin
    /// with no mass (storage a decomposed run fills or never reads).
    pub fn select(&self, from: &[Option<u32>]) -> Elements {
        fn pick<T: Clone>(v: &[T], from: &[Option<u32>], none: T) -> Vec<T> {
            from.iter().map(|k| k.map_or_else(|| none.clone(), |k| v[k as usize].clone())).collect()
        }
        let z = Vec3::zeros();
        Elements {
            pos: pick(&self.pos, from, z),
            vel: pick(&self.vel, from, z),
            orient: pick(&self.orient, from, Quat::identity()),
            omega: pick(&self.omega, from, z),
            force: pick(&self.force, from, z),
            torque: pick(&self.torque, from, z),
            force_diss: pick(&self.force_diss, from, z),
            torque_diss: pick(&self.torque_diss, from, z),
            force_local: pick(&self.force_local, from, z),
            pair_force: pick(&self.pair_force, from, z),
            pair_torque: pick(&self.pair_torque, from, z),
            torque_local: pick(&self.torque_local, from, z),
            mass: pick(&self.mass, from, 0.0),
            inertia: pick(&self.inertia, from, z),
            applied_force: pick(&self.applied_force, from, z),
            applied_torque: pick(&self.applied_torque, from, z),
            trans_dof: pick(&self.trans_dof, from, [Dof::Free; 3]),
            rot_dof: pick(&self.rot_dof, from, [Dof::Free; 3]),
            reaction_force: pick(&self.reaction_force, from, z),
            reaction_torque: pick(&self.reaction_torque, from, z),
            anchor: pick(&self.anchor, from, z),
            group: pick(&self.group, from, 0),
            tag: pick(&self.tag, from, 0),
            tag_names: self.tag_names.clone(),
        }
    }

    /// Returns the id of tag `name`, creating it if new.
    pub fn intern_tag(&mut self, name: &str) -> u16 {
        if let Some(k) = self.tag_names.iter().position(|t| t == name) {
            return k as u16;
        }
        self.tag_names.push(name.to_string());
        (self.tag_names.len() - 1) as u16
    }

    /// The id of tag `name`, if it exists.
    pub fn tag_id(&self, name: &str) -> Option<u16> {
        self.tag_names.iter().position(|t| t == name).map(|k| k as u16)
    }

    /// State of element `i` as the force laws see it.
    #[inline]
    pub fn state(&self, i: usize) -> BodyState {
        BodyState { pos: self.pos[i], vel: self.vel[i], orient: self.orient[i], omega: self.omega[i] }
    }

    /// World-frame inertia tensor of element `i`, eV·fs².
    pub fn world_inertia(&self, i: usize) -> Mat3 {
        let r = self.orient[i].to_rotation_matrix().into_inner();
        r * Mat3::from_diagonal(&self.inertia[i]) * r.transpose()
    }

    /// Translational kinetic energy of element `i`, eV.
    pub fn kinetic_translational(&self, i: usize) -> f64 {
        0.5 * self.mass[i] * self.vel[i].norm_squared()
    }

    /// Rotational kinetic energy of element `i`, eV.
    pub fn kinetic_rotational(&self, i: usize) -> f64 {
        let wb = self.orient[i].inverse_transform_vector(&self.omega[i]);
        0.5 * wb.component_mul(&self.inertia[i]).dot(&wb)
    }

    /// World-frame angular momentum of element `i` about its centre, eV·fs.
    pub fn spin_angular_momentum(&self, i: usize) -> Vec3 {
        let wb = self.orient[i].inverse_transform_vector(&self.omega[i]);
        self.orient[i] * wb.component_mul(&self.inertia[i])
    }

    /// Total mass, eV·fs²/Å².
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }
}
