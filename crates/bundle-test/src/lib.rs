//! # bundle-test
//!
//! Bundle assembly, loading protocol, observables and the `bundle-test`
//! command. Not yet implemented: this crate is filled by the bundle-test issue.
