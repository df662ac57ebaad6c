//! The physics world driven by the arm twin: pillows rest, a pinch moves them, misses miss.

use nalgebra::Point3;
use niryo_one::kinematics::{Joints, ik_top_down};
use niryo_one::tool::Tool;
use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig, Origin, Outcome};
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::{GraspEvent, World};

struct Rig {
    arm: Arm,
    world: World,
    events: Vec<GraspEvent>,
}

impl Rig {
    fn new(start: BedPose) -> Rig {
        let site = Site::paper_default();
        let mut world = World::new(&site, PhysicsParams::default());
        world.add_pillow(0, &PillowKind::paper_orange(), start);
        world.settle(2.0);
        Rig {
            arm: Arm::ready(ArmConfig::default(), Joints::RESTING),
            world,
            events: vec![],
        }
    }

    fn run_until_done(&mut self, id: u64) -> Outcome {
        let dt = self.world.params().dt_s as f64;
        for _ in 0..20_000 {
            let f = self.arm.step(dt);
            if let Some(e) = self.world.step(&mut self.arm) {
                self.events.push(e);
            }
            if let Some(f) = f {
                assert_eq!(f.id, id);
                return f.outcome;
            }
        }
        panic!("command {id} did not finish");
    }

    fn go(&mut self, q: Joints) {
        let id = self.arm.start_move(Origin::Modbus, q).unwrap();
        assert_eq!(self.run_until_done(id), Outcome::Success);
    }

    fn gripper(&mut self, close: bool) {
        let id = self
            .arm
            .start_gripper(Origin::Modbus, Tool::Gripper1, close, 500)
            .unwrap();
        assert_eq!(self.run_until_done(id), Outcome::Success);
    }

    fn top_down(&self, x: f64, y: f64, z: f64, yaw: f64) -> Joints {
        ik_top_down(&Point3::new(x, y, z), yaw, Tool::Gripper1, &self.arm.joints()).unwrap()
    }

    fn pose(&self) -> BedPose {
        self.world.truth()[0].pose
    }

    /// The paper's naive Pillow Move, grasping `offset` from where the pillow really is.
    fn naive_move(&mut self, target: BedPose, grasp_offset: [f64; 2]) {
        let from = self.pose();
        let top = self.world.truth()[0].top_z_m;
        let (gx, gy) = (from.x_m + grasp_offset[0], from.y_m + grasp_offset[1]);
        let grasp_z = top - 0.015;
        let yaw0 = from.theta_rad + std::f64::consts::FRAC_PI_2;
        let turn = pillow_protocol::geometry::half_turn_difference_rad(from.theta_rad, target.theta_rad);
        self.go(self.top_down(gx, gy, grasp_z + 0.05, yaw0));
        self.go(self.top_down(gx, gy, grasp_z, yaw0));
        self.gripper(true);
        let n = 8;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (gx + t * (target.x_m - from.x_m), gy + t * (target.y_m - from.y_m));
            self.go(self.top_down(x, y, grasp_z, yaw0 + t * turn));
        }
        self.gripper(false);
        let (x, y) = (gx + target.x_m - from.x_m, gy + target.y_m - from.y_m);
        self.go(self.top_down(x, y, grasp_z + 0.06, yaw0 + turn));
        self.world.settle(2.0);
    }
}

#[test]
fn a_pillow_rests_where_it_was_put() {
    let start = BedPose::new(0.30, -0.05, 0.4);
    let rig = Rig::new(start);
    let t = rig.world.truth();
    assert_eq!(t.len(), 1);
    assert!(t[0].pose.distance_m(&start) < 0.003, "{:?}", t[0].pose);
    assert!(t[0].pose.angle_error_rad(&start) < 0.01);
    let top = t[0].top_z_m - rig.world.bed_top_z_m();
    assert!((top - 0.065).abs() < 0.004, "top {top}");
    assert!(rig.world.is_at_rest());
}

#[test]
fn a_centre_grasp_moves_the_pillow_to_the_target() {
    let start = BedPose::new(0.30, -0.06, 0.3);
    let target = BedPose::new(0.28, 0.08, -0.3);
    let mut rig = Rig::new(start);
    rig.naive_move(target, [0.0, 0.0]);
    assert!(
        matches!(rig.events.first(), Some(GraspEvent::Pinched { pillow_id: 0 })),
        "{:?}",
        rig.events
    );
    let end = rig.pose();
    let (d, a) = (end.distance_m(&target), end.angle_error_rad(&target).to_degrees());
    eprintln!("events {:?} end {end:?} d {d:.4} a {a:.2}", rig.events);
    assert!(
        d < 0.037 && a < 15.0,
        "ended {end:?}: {d:.3} m, {a:.1}° from the target"
    );
    // and it really moved: 14 cm and 34°
    assert!(end.distance_m(&start) > 0.10);
}

#[test]
fn a_grasp_beside_the_pillow_closes_on_nothing() {
    let start = BedPose::new(0.30, 0.0, 0.0);
    let mut rig = Rig::new(start);
    // 10 cm off across the short side: beside the pillow
    rig.naive_move(BedPose::new(0.30, 0.10, 0.0), [0.0, 0.10]);
    assert!(
        rig.events.contains(&GraspEvent::ClosedOnNothing),
        "{:?}",
        rig.events
    );
    assert!(rig.pose().distance_m(&start) < 0.01);
}
