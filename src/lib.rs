pub mod field;
pub mod learn;
