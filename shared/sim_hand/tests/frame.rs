//! A closed simulated grasp becomes a valid tactile frame carrying what the hand felt.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::Header;
use sim_world::{PoseError, SimWorld, WorldSettings};
use world::load_object;

#[test]
fn frame_carries_joints_readings_contacts_and_hand_pose() {
    let item = load_object("novel:paint_bottle", &world::default_objects_dir()).unwrap();
    let g = item.grasp(None).unwrap().to_pose().unwrap();
    let sim = SimWorld::new(
        item.object.clone(),
        PoseError {
            x_mm: 5.0,
            y_mm: -5.0,
            theta_deg: 3.0,
        },
        true,
        WorldSettings::default(),
    );
    let out = sim.execute(&g.hand_in_object, g.spread).unwrap();
    let header = Header {
        trial: 2,
        attempt: 1,
        seq: 3,
        _reserved: 0,
        sent_ns: 77,
    };
    let f = sim_hand::tactile_frame(header, &out);
    assert_eq!(f.validate(), Ok(()));
    assert_eq!(f.header, header);
    assert_eq!(f.joints, out.joints.recorded());
    let (contacts, cells) = f.active_contacts();
    assert_eq!(contacts.len(), out.tactile.contacts.len());
    assert!(contacts.len() >= 6);
    for ((p, &cell), c) in contacts.iter().zip(cells).zip(&out.tactile.contacts) {
        assert_eq!(*p, <[f32; 3]>::from(c.position.coords));
        assert_eq!(cell as usize, c.cell);
        assert!(f.readings[cell as usize] > 0.0);
    }
    let t = out.hand_pose.translation.vector;
    assert_eq!(&f.hand_pose[..3], &[t.x, t.y, t.z]);
}
