//! Real-time plumbing (filled in).
