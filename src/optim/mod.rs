//! Optimisers (Adam).
