//! How an unstable grasp should move, as the experience-query process answers it and the
//! offline tools call it in-process: Algorithm 1 over the memory-mapped database
//! ([`ExperienceAdvisor`]), and far from all experience a grasp planned on the quadratic
//! patches the hand felt exploring ([`patches`]). No transport and no state between
//! messages: the process keeps the latest frames and its counters (services/experience_query).

pub mod experience_advisor;
pub mod patches;

pub use experience_advisor::ExperienceAdvisor;
pub use patches::{LocalGeometryError, LocalGeometrySettings, LocalPlan};
