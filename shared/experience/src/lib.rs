//! The tactile experience database: what it holds (`schema`), how it is built (`build`),
//! the file with its header (`file`), and reading it in place (`reader`).

pub mod build;
pub mod file;
pub mod query;
pub mod reader;
pub mod schema;

pub use build::{build, build_reporting, BuildError, Progress};
pub use file::{write_database, DbError, ExperienceDb, Header};
pub use reader::{AdjustmentEnvelope, ShapeError};
pub use schema::{ArchivedExperienceData, ExperienceData};
