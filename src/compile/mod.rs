//! compile (placeholder until its issue lands).
