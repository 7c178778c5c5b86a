//! (module under construction)
pub mod plot;
