//! FALCON and TD-FALCON: fusion ART networks that learn by reinforcement and take symbolic rules.

pub mod env;
pub mod rules;

pub use env::{EnvError, Environment, Reset, Step};
