//! FALCON and TD-FALCON: fusion ART networks that learn by reinforcement and take symbolic rules.

pub mod agent;
pub mod art;
pub mod env;
pub mod persist;
pub mod rules;
pub mod synthetic;

pub use env::{EnvError, Environment, Reset, Step};
