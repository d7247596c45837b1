//! The symbolic expression graph: a hash-consed DAG of nodes in an arena, addressed by
//! [`Id`]. Building a node through [`Graph`] folds constants and applies the identities that
//! keep derivatives small, and hash-consing makes every common sub-expression shared for free.
//!
//! - [`graph`]: the arena, nodes and smart constructors;
//! - [`deriv`]: the derivative multi-index every stage of the pipeline names jets by;
//! - [`builtins`]: the ONE table of built-ins (name, arity, doc, value and partial kernels);
//! - [`reference`]: the built-ins' reference text (`talus builtins`);
//! - [`scalar`]: comparisons and the exact integer power, shared by every evaluator;
//! - [`diff`]: ∂/∂coordinate by the chain rule, down to network-output jets;
//! - [`print`]: plain-math and LaTeX printing;
//! - [`eval`]: a fast pointwise evaluator for expressions without network leaves.

pub mod builtins;
pub mod deriv;
pub mod diff;
pub mod eval;
pub mod graph;
pub mod print;
pub mod reference;
pub mod scalar;

pub use builtins::Fun;
pub use deriv::{Deriv, MAX_COORDS};
pub use graph::{Graph, Id, Leaf, MAX_OUTPUTS, MAX_PARAMS, MAX_SITES, Node, Site};
pub use scalar::CmpOp;
