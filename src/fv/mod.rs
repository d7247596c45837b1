//! fv (placeholder until its issue lands).
