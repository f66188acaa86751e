//! The commands of `tgrasp-db`, one module each, callable from tests and other tools: the
//! experience database (`database`: build, inspect, verify), one simulated grasp (`probe`,
//! `query`, `explore`, `plan`), evaluations of the method in-process (`eval_adjust`,
//! `sweep`, `agreement`), the stability classifier's data and training (`stability`), the
//! project's own test meshes (`mesh`), and SVG plots (`svg`).
//!
//! A tool's library: its commands report errors with anyhow, as its binary does.

pub mod agreement;
pub mod database;
pub mod eval_adjust;
pub mod evaluation;
pub mod explore;
pub mod mesh;
pub mod plan;
pub mod probe;
pub mod query;
pub mod shapes;
pub mod stability;
pub mod svg;
pub mod sweep;
