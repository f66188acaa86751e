//! Every message type built from arbitrary bits (NaN, infinities, huge and negative numbers,
//! any id or count): `validate` never panics, and what it lets through is what a receiver
//! relies on. Adjustments are also held to the envelope: what passes is within it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::*;
use proptest::prelude::*;

const CASES: u32 = 10_000;

/// Takes words off the front of an arbitrary word list.
struct Bits<'a>(std::slice::Iter<'a, u32>);

impl Bits<'_> {
    fn u32(&mut self) -> u32 {
        *self.0.next().unwrap_or(&0)
    }
    fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }
    fn u64(&mut self) -> u64 {
        (self.u32() as u64) << 32 | self.u32() as u64
    }
    fn arr<const N: usize>(&mut self) -> [f32; N] {
        std::array::from_fn(|_| self.f32())
    }
    fn header(&mut self) -> Header {
        Header {
            trial: self.u32(),
            attempt: self.u32(),
            seq: self.u32(),
            _reserved: self.u32(),
            sent_ns: self.u64(),
        }
    }
}

/// A word that is often a plain small number or a plain float, sometimes anything.
fn word() -> impl Strategy<Value = u32> {
    prop_oneof![
        any::<u32>(),
        (0u32..4),
        (-2.0f32..2.0).prop_map(f32::to_bits),
        (-200.0f32..200.0).prop_map(f32::to_bits),
        Just(f32::NAN.to_bits()),
        Just(f32::INFINITY.to_bits()),
        Just(f32::MAX.to_bits()),
    ]
}

fn words(n: usize) -> impl Strategy<Value = Vec<u32>> {
    prop::collection::vec(word(), n)
}

fn finite_all(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(CASES))]

    #[test]
    fn trial_starts_and_setups(w in words(16)) {
        let mut b = Bits(w.iter());
        let start = TrialStart { header: b.header(), object: b.u32(), adjust: b.u32() };
        if start.validate().is_ok() {
            prop_assert!(start.object < MAX_OBJECTS && start.adjust <= 1);
        }
        let setup = TrialSetup {
            header: b.header(), object: b.u32(), adjust: b.u32(), pose_error: b.arr(), _reserved: 0,
        };
        if setup.validate().is_ok() {
            prop_assert!(setup.object < MAX_OBJECTS && setup.adjust <= 1);
            prop_assert!(finite_all(&setup.pose_error));
            prop_assert!(setup.pose_error[2].abs() <= std::f32::consts::PI);
        }
    }

    #[test]
    fn pose_estimates_and_commands(w in words(32)) {
        let mut b = Bits(w.iter());
        let pose = ObjectPoseEstimate {
            header: b.header(), object: b.u32(), _reserved: 0, pose: b.arr(), _pad: 0,
        };
        if pose.validate().is_ok() {
            prop_assert!(finite_all(&pose.pose));
            let q = &pose.pose[3..];
            prop_assert!(((q.iter().map(|v| v * v).sum::<f32>()).sqrt() - 1.0).abs() <= 1e-3);
        }
        let command = GraspCommand { header: b.header(), hand_pose: b.arr(), spread: b.f32(), plan: b.u32(), _pad: 0 };
        if command.validate().is_ok() {
            prop_assert!(finite_all(&command.hand_pose) && command.spread.abs() <= 4.0);
            prop_assert!(command.plan <= 1);
        }
    }

    #[test]
    fn verdicts(w in words(13)) {
        let mut b = Bits(w.iter());
        let v = StabilityVerdict {
            header: b.header(), stable: b.u32(), confidently_unstable: b.u32(), _pad: 0,
            score: b.f32(),
            frame_sent_ns: b.u64(), frame_received_ns: b.u64(),
        };
        if v.validate().is_ok() {
            prop_assert!(v.stable <= 1 && v.score.is_finite());
            prop_assert!(v.stable + v.confidently_unstable <= 1);
        }
    }

    #[test]
    fn adjustments_within_the_envelope(w in words(32)) {
        let mut b = Bits(w.iter());
        let a = Adjustment {
            header: b.header(), decision: b.u32(), nearest_stable_distance: b.f32(),
            nearest_experience_distance: b.f32(), _pad: 0, position: b.arr(),
            orientation: b.arr(), spread: b.f32(), frame_sent_ns: b.u64(),
            verdict_received_ns: b.u64(), patch_count: b.u32(),
            patch_residual_mm: b.arr(), _pad2: 0, local_geometry_ns: b.u64(),
        };
        let limits = AdjustmentLimits { position_mm: 40.0, rotation_rad: 0.4, spread_rad: 0.1 };
        if a.validate().and_then(|()| limits.check(&a)).is_ok() {
            let p = a.position;
            prop_assert!((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= 40.1);
            prop_assert!(AdjustmentLimits::rotation_angle(&a.orientation) <= 0.402);
            prop_assert!(a.spread.abs() <= 0.1002);
        }
    }

    #[test]
    fn frames(w in words(430)) {
        let mut b = Bits(w.iter());
        let mut f = TactileFrame::empty(b.header());
        f.joints = b.arr();
        f.readings = b.arr();
        f.contact_count = b.u32() % 128;
        for c in f.contacts.iter_mut() {
            *c = b.arr();
        }
        for c in f.contact_cells.iter_mut() {
            *c = b.u32() as u8;
        }
        f.hand_pose = b.arr();
        if f.validate().is_ok() {
            let (contacts, cells) = f.active_contacts();
            prop_assert!(f.contact_count as usize <= CELLS);
            prop_assert!(cells.iter().all(|&c| (c as usize) < CELLS));
            prop_assert!(finite_all(contacts.as_flattened()));
            prop_assert!(f.readings.iter().all(|r| (0.0..=1.0).contains(r)));
        }
    }

    #[test]
    fn explorations(w in words(160), count in prop_oneof![0u32..40, any::<u32>()]) {
        // The scalars and the first points from the words; any point count, in range or not.
        let mut b = Bits(w.iter());
        let mut e = ExplorationResult::empty(b.header(), b.f32());
        e.moves = b.u32();
        e.blocked_moves = b.u32();
        e.gravity = b.arr();
        e.on_table = b.u32();
        e.table_point_mm = b.arr();
        e.table_normal = b.arr();
        for k in 0..16 {
            e.points[k] = b.arr();
            e.normals[k] = b.arr();
            e.pads[k] = b.u32() as u8;
        }
        e.point_count = count;
        if e.validate().is_ok() {
            let (points, normals, pads) = e.felt();
            prop_assert!(points.len() == e.point_count as usize && points.len() <= MAX_FELT_POINTS);
            prop_assert!(finite_all(points.as_flattened()) && finite_all(normals.as_flattened()));
            prop_assert!(pads.iter().all(|&p| p <= 3));
            prop_assert!(e.spread.is_finite());
        }
    }

    #[test]
    fn reports(w in words(140)) {
        let mut b = Bits(w.iter());
        let mut r = TrialReport {
            header: b.header(), object: b.u32(), adjust: b.u32(), score: b.f32(),
            adjustments: b.u32(), lifted: b.u32(), held_through_shake: b.u32(),
            force_closure: b.u32(), epsilon: b.f32(), max_displacement_mm: b.f32(),
            max_rotation_deg: b.f32(), fail_reason: b.u32(), attempt_count: b.u32(),
            moved_during: b.u32(), dropped_at: b.u32(),
            attempts: [AttemptTrace::EMPTY; MAX_ATTEMPTS],
        };
        for a in r.attempts.iter_mut() {
            a.stable = b.u32();
            a.score = b.f32();
            a.decision = b.u32();
        }
        if r.validate().is_ok() {
            prop_assert!((0.0..=1.0).contains(&r.score) && r.reason().is_some());
            prop_assert!(r.moved_during().is_some() && r.dropped_at().is_some());
            prop_assert!(r.traced_attempts().len() == r.attempt_count as usize);
        }
    }
}

#[test]
fn the_envelope_refuses_what_a_flipped_bit_makes_of_a_good_adjustment() {
    let good = Adjustment {
        nearest_stable_distance: 20.0,
        nearest_experience_distance: 12.0,
        ..Adjustment::moving(
            Header::default(),
            Decision::Adjust,
            [3.0, -12.0, 1.0],
            [0.995, 0.0, 0.0, 0.0998],
            0.05,
        )
    };
    let limits = AdjustmentLimits {
        position_mm: 40.0,
        rotation_rad: 0.4,
        spread_rad: 0.1,
    };
    assert_eq!(good.validate(), Ok(()));
    assert_eq!(limits.check(&good), Ok(()));
    // The case: one bit in y's exponent makes -12 mm into about -4e19 mm.
    let mut bad = good;
    bad.position[1] = f32::from_bits(good.position[1].to_bits() ^ (1 << 29));
    assert!(bad.position[1].abs() > 1e18, "{}", bad.position[1]);
    assert_eq!(
        bad.validate(),
        Ok(()),
        "finite: validate alone lets it through"
    );
    let e = limits.check(&bad).unwrap_err();
    assert!(e.to_string().contains("Adjustment.position"), "{e}");
    // Every single-bit flip of the position, spread and orientation: refused or harmless;
    // setting the top exponent bit (a factor of 2^128 or more) refused in every field (where
    // it is set already, clearing it makes the value tiny: harmless).
    let (mut refused_top, mut grown_top) = (0, 0);
    for bit in 0..32 {
        for field in 0..8 {
            let mut a = good;
            let v = match field {
                0..=2 => &mut a.position[field],
                3..=6 => &mut a.orientation[field - 3],
                _ => &mut a.spread,
            };
            let grows = bit == 30 && v.to_bits() & (1 << 30) == 0;
            grown_top += grows as usize;
            *v = f32::from_bits(v.to_bits() ^ (1 << bit));
            match a.validate().and_then(|()| limits.check(&a)) {
                Ok(()) => {
                    let p = a.position;
                    assert!((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() <= 40.1);
                    assert!(a.spread.abs() <= 0.1002);
                }
                Err(_) => refused_top += grows as usize,
            }
        }
    }
    assert!(grown_top >= 5, "{grown_top}");
    assert_eq!(
        refused_top, grown_top,
        "a value grown 2^128-fold is refused in every field"
    );
}
