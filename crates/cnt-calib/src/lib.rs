//! # cnt-calib
//!
//! Model parameters from atomistic constants and the faer least-squares vdW
//! fit. Not yet implemented: this crate is filled by the cnt-calib issue.
