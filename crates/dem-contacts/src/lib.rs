//! # dem-contacts
//!
//! Force laws of the CNT DEM model (parallel and EVM bonds, anisotropic and
//! isotropic vdW contacts, viscous damping, cross-link contact bonds).
//! Not yet implemented: this crate is filled by the dem-contacts issue.
