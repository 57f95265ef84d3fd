//! Symbolic IF-THEN rules: schema, language, translation, insertion and extraction.

pub mod schema;

pub use schema::{AttrValue, Attribute, Kind, Role, Schema, SchemaBuilder, SchemaError};
