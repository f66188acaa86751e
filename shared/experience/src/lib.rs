//! The tactile experience database: what it holds (`schema`), the file with its header
//! (`file`), reading it in place (`reader`) and the query (`query`). It simulates nothing:
//! building it is `experience_build`'s, so the query process links no simulator.

pub mod file;
pub mod query;
pub mod reader;
pub mod schema;

pub use file::{write_database, DbError, ExperienceDb, Header};
pub use reader::{AdjustmentEnvelope, ShapeError};
pub use schema::{ArchivedExperienceData, ExperienceData};
