//! Holds no code: the workspace end-to-end test lives in `reproduce.rs`.
