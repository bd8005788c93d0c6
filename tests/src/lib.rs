//! Cross-crate integration tests of the workspace live in `tests/tests/`.
//! This library holds nothing but their shared description.
