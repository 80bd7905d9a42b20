//! The integration tests, one module per subject, linked into one test binary: eighteen
//! binaries each linking axum, tokio and clarabel made the first `cargo test` mostly linking.
//! Run one subject with `cargo test --release --test it <module>::`, e.g. `service::`.

mod common;

mod api_versions;
mod batch;
mod dashboard;
mod general;
mod geo;
mod hardening;
mod landing;
mod layers;
mod mavlink;
mod model;
mod navigation;
mod operations;
mod planners;
mod robustness;
mod security;
mod service;
mod shield;
mod swarm_store;
mod training;
