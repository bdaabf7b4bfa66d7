//! Cross-crate integration tests of cnt-dem live in `tests/tests/`.
