//! The `.pinn` spec language: parse text into a syntax tree, check it, and resolve every
//! name into the symbolic graph.
//!
//! - [`ast`]: the syntax tree with spans;
//! - [`parse`]: pest grammar (`grammar/pinn.pest`) → syntax tree;
//! - [`diag`]: diagnostics rendered rustc-style;
//! - [`check`]: name resolution and validation → [`Model`];
//! - [`model`]: the checked problem: coordinates, network, equations, loss terms, schedule;
//! - [`data`]: observation CSV files;
//! - [`overrides`]: `--set name=value` applied to the syntax tree;
//! - [`spans`]: one walk over every span of a syntax tree.
//!
//! A spec is loaded through `crate::load`, the one public way in: it runs this room's checks
//! and then those of the blocks the spec hands on to other rooms (the reference solver's
//! roles, the memory estimate). This room's own loaders are crate-private for that reason.

pub mod ast;
pub mod diag;
pub mod parse;

pub use diag::{Diagnostic, Severity, Source};
pub mod check;
pub mod data;
pub mod model;
pub mod overrides;
pub mod spans;
pub mod summary;

pub use check::LoadError;
pub(crate) use check::{check_source, load};
pub use model::Model;
