//! Cross-crate integration tests; they live in `tests/` and read the files in `scenarios/`.
