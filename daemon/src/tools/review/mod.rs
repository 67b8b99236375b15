//! `dujd review` (filled in).
