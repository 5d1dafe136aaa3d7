//! Safe outputs and untrusted inputs for every garm binary.
//!
//! The house rules this crate enforces in one place:
//!
//! - **Nothing overwritten without `--force`** ([`check_output`]), and never an
//!   input (an output that overlaps an input is refused even with `force`).
//! - **No partial outputs**: a command writes into a [`Staged`] temporary sibling
//!   of its output and renames it into place only when complete; the temporary
//!   path is removed on error (drop) and on Ctrl-C ([`interrupt::install`]).
//! - **Disk space checked first** where the output size follows from the
//!   arguments ([`space::ensure_free`]).
//! - **Images by content, not by extension** ([`sniff::ImageFormat::sniff`]).
//! - **Untrusted files read with a size limit** ([`read::read_bounded`]).
//! - **One `main`**: the Ctrl-C handler, SIGPIPE and the error line of every binary
//!   ([`run_main`]).

pub mod binary;
pub mod error;
pub mod interrupt;
pub mod lock;
pub mod read;
pub mod sniff;
pub mod space;
pub mod staged;

pub use binary::run_main;
pub use error::IoError;
pub use lock::OutputLock;
pub use sniff::ImageFormat;
pub use staged::{Staged, check_distinct, check_output};
