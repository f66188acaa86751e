//! Checks of the fast path's internals that need its private parts: the structure-of-arrays
//! neighbour distances against the reference arithmetic, and every lower bound of an entry
//! against its exact distance, on the wide test database.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use super::distance::{grasp_distance, SoaContacts};
use super::{ActualGrasp, ExperienceQuery, QuerySettings};
use crate::schema::{BLOCK_ENTRIES, GROUP_BLOCKS};
use crate::ExperienceDb;
use rand::{Rng, SeedableRng};
use sim_world::PoseError;
use std::path::Path;

impl ExperienceQuery<'_> {
    /// Every stable grasp's distance by the reference arithmetic and by the fast one,
    /// nearest first, and the nearest by the pruned search, for tests.
    fn stable_distances_both_ways(
        &self,
        actual: &ActualGrasp,
    ) -> (Vec<f32>, Vec<f32>, Option<(f32, usize)>) {
        let mut soa = SoaContacts::new(actual);
        let all: Vec<usize> = (0..self.data.stable.len()).collect();
        let fast = self.ranked(&all, &mut soa).iter().map(|n| n.0).collect();
        let pruned = self.nearest_stable_pruned(&all, &mut soa, &mut 0);
        let reference = (0..self.data.stable.len())
            .map(|i| {
                grasp_distance(
                    self.settings.alpha,
                    actual,
                    self.stable_spread(i),
                    self.data.stable_contacts_of(i),
                )
            })
            .collect();
        (sorted_n_values(reference, self.settings.k), fast, pruned)
    }

    /// The lower bounds the fast path has for entry `j` (its group's, its block's, its
    /// own) and its exact distance, for tests: each bound must be at most the distance.
    fn bounds_of(&self, actual: &ActualGrasp, j: usize) -> [f32; 4] {
        let soa = SoaContacts::new(actual);
        let alpha = self.settings.alpha;
        let block = j / BLOCK_ENTRIES;
        let (boxes, counts) = self.data.entry_pad_bounds(j);
        let base = alpha * (actual.spread - self.entry_spread(j)).abs();
        [
            soa.record_bound(
                &self.data.group_bounds(block / GROUP_BLOCKS),
                alpha,
                f32::INFINITY,
            ),
            soa.record_bound(&self.data.block_bounds(block), alpha, f32::INFINITY),
            base + soa
                .chamfer_bound(
                    &boxes,
                    &counts,
                    self.data.entry_contact_count(j),
                    f32::INFINITY,
                )
                .0,
            grasp_distance(
                alpha,
                actual,
                self.entry_spread(j),
                self.data.entry_contacts(j),
            ),
        ]
    }
}

fn sorted_n_values(mut all: Vec<f32>, n: usize) -> Vec<f32> {
    all.retain(|d| d.is_finite());
    all.sort_by(f32::total_cmp);
    all.truncate(n);
    all
}

/// The wide test database (tests/data/db-wide.toml at the workspace root): four models, a
/// coarse grid over the paper's whole range, built, written and opened.
fn wide_db() -> ExperienceDb {
    let text = include_str!("../../../../tests/data/db-wide.toml");
    let config = config::DbConfig::parse(text, Path::new("db-wide.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("tgrasp-exp-query-unit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("wide.rkyv");
    // Built by the builder's crate, read by this one: they share the file, not the types.
    let progress = experience_build::Progress::default();
    experience_build::build_database_file(&config, text, 2, &progress, &path).unwrap();
    let db = ExperienceDb::open(&path).unwrap();
    // The map keeps the data alive; the file can go.
    std::fs::remove_file(&path).unwrap();
    let _ = std::fs::remove_dir(&dir);
    db
}

/// A grasp as the hand felt it: spread, contacts, their cells.
struct Felt {
    spread: f32,
    contacts: Vec<[f32; 3]>,
    cells: Vec<u8>,
}

impl Felt {
    /// As the query takes it (no gravity: compared with every stable grasp).
    fn actual(&self) -> ActualGrasp<'_> {
        ActualGrasp {
            spread: self.spread,
            contacts: &self.contacts,
            cells: &self.cells,
            down: None,
        }
    }
}

/// A closed grasp on the database's `i`-th model (cyclically) with a random pose error over
/// the paper's ranges.
fn feel_random(db: &ExperienceDb, rng: &mut rand_chacha::ChaCha8Rng, i: usize) -> Option<Felt> {
    let error = PoseError::sample_paper_ranges(rng);
    let spec = db.data().model_spec(i % db.data().stable.len());
    let felt = experience_build::replay_grasp(&spec, error)?;
    Some(Felt {
        spread: felt.joints[0],
        contacts: felt.contacts,
        cells: felt.cells,
    })
}

#[test]
fn every_bound_is_at_most_the_distance_and_stable_distances_match_the_reference() {
    let db = wide_db();
    let q = ExperienceQuery::new(db.data(), QuerySettings::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let entries = db.data().entry_count();
    let (mut checked, mut tight) = (0usize, 0usize);
    for i in 0..20 {
        let Some(felt) = feel_random(&db, &mut rng, i) else {
            continue;
        };
        let actual = felt.actual();
        // The structure-of-arrays stable-grasp distances are the reference's, bit for bit,
        // and the pruned search finds the nearest.
        let (reference, fast, pruned) = q.stable_distances_both_ways(&actual);
        assert_eq!(reference, fast);
        assert_eq!(pruned.map(|n| n.0), reference.first().copied());
        for _ in 0..200 {
            let j = rng.random_range(0..entries);
            let [group, block, entry, exact] = q.bounds_of(&actual, j);
            if !exact.is_finite() {
                continue;
            }
            assert!(
                group <= block + 1e-3 && block <= entry + 1e-3 && entry <= exact + 1e-3,
                "entry {j}: group {group} block {block} entry {entry} exact {exact}"
            );
            checked += 1;
            tight += (entry > 0.5 * exact) as usize;
        }
    }
    // The bounds hold everywhere, and are not trivially zero.
    assert!(checked >= 1000, "{checked}");
    assert!(
        tight * 4 >= checked,
        "{tight} of {checked} entry bounds above half the distance"
    );
}

#[test]
fn no_level_of_bounds_exceeds_the_nearest_distance_it_covers() {
    let db = wide_db();
    let q = ExperienceQuery::new(db.data(), QuerySettings::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut per_level = std::collections::HashMap::new();
    for i in 0..6 {
        let Some(felt) = feel_random(&db, &mut rng, i) else {
            continue;
        };
        let actual = felt.actual();
        for t in q.bound_tightness(&actual) {
            assert!(
                t.bound <= t.nearest + 1e-3,
                "{:?}: bound {} above the nearest distance {}",
                t.level,
                t.bound,
                t.nearest
            );
            let (records, tight) = per_level.entry(format!("{:?}", t.level)).or_insert((0, 0));
            *records += 1;
            *tight += (t.nearest.is_finite() && t.bound > 0.5 * t.nearest) as usize;
        }
    }
    // Every level is there, and entry and block bounds are mostly within half the distance.
    assert_eq!(per_level.len(), 4, "{per_level:?}");
    for level in ["Block", "Entry"] {
        let (records, tight) = per_level[level];
        assert!(
            tight * 2 >= records,
            "{level}: {tight} of {records} above half"
        );
    }
}
