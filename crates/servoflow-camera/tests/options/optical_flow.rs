//! `optical_flow` options (below).
