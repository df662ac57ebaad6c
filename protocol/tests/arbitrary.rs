//! Seeded generators of arbitrary, valid protocol messages (finite floats, valid ids).

use pillow_protocol::camera::*;
use pillow_protocol::edge_to_host::*;
use pillow_protocol::geometry::*;
use pillow_protocol::host_to_edge::*;
use pillow_protocol::keys::{HostId, RobotId};
use pillow_protocol::operator::*;
use pillow_protocol::sim::*;
use pillow_protocol::site::{Site, ToolName};
use pillow_protocol::vision::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub struct G(pub ChaCha8Rng);

impl G {
    pub fn new(seed: u64) -> G {
        G(ChaCha8Rng::seed_from_u64(seed))
    }
    pub fn f(&mut self) -> f64 {
        match self.0.gen_range(0..4) {
            0 => 0.0,
            1 => self.0.gen_range(-1.0..1.0),
            2 => self.0.gen_range(-1e6..1e6),
            _ => f64::from_bits(self.0.r#gen::<u64>() & !(0x7ff << 52) | (0x3ff << 52)),
        }
    }
    pub fn f32(&mut self) -> f32 {
        self.0.gen_range(-10.0..10.0)
    }
    pub fn u(&mut self, hi: u64) -> u64 {
        self.0.gen_range(0..=hi)
    }
    pub fn b(&mut self) -> bool {
        self.0.r#gen()
    }
    pub fn s(&mut self) -> String {
        let n = self.0.gen_range(0..12);
        (0..n).map(|_| self.0.gen_range(' '..='~')).collect::<String>() + if self.b() { "é→" } else { "" }
    }
    pub fn id_text(&mut self) -> String {
        let n = self.0.gen_range(1..=64);
        (0..n)
            .map(|_| {
                let c = b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.";
                c[self.0.gen_range(0..c.len())] as char
            })
            .collect()
    }
    pub fn host(&mut self) -> HostId {
        HostId::new(self.id_text()).unwrap()
    }
    pub fn robot(&mut self) -> RobotId {
        RobotId::new(self.id_text()).unwrap()
    }
    pub fn vec<T>(&mut self, max: usize, mut f: impl FnMut(&mut G) -> T) -> Vec<T> {
        let n = self.0.gen_range(0..=max);
        (0..n).map(|_| f(self)).collect()
    }
    pub fn pose(&mut self) -> BedPose {
        BedPose::new(self.f(), self.f(), self.0.gen_range(-1.5..1.5))
    }
    pub fn pose3(&mut self) -> Pose3 {
        Pose3 {
            x_m: self.f(),
            y_m: self.f(),
            z_m: self.f(),
            roll_rad: self.f(),
            pitch_rad: self.f(),
            yaw_rad: self.f(),
        }
    }
    pub fn size(&mut self) -> PillowSize {
        PillowSize {
            length_m: self.f(),
            width_m: self.f(),
            height_m: self.f(),
        }
    }
    pub fn polygon(&mut self) -> PolygonInRobot {
        PolygonInRobot {
            vertices_m: self.vec(8, |g| [g.f(), g.f()]),
        }
    }
    pub fn pillow_ref(&mut self) -> PillowRef {
        PillowRef {
            id: self.u(u32::MAX as u64) as u32,
            pose: self.pose(),
            size: self.size(),
        }
    }
    pub fn tool(&mut self) -> ToolName {
        [ToolName::Gripper1, ToolName::Gripper2, ToolName::Gripper3][self.0.gen_range(0..3)]
    }
    pub fn site(&mut self) -> Site {
        let mut s = Site::paper_default();
        s.name = self.s();
        s.bed.top_z_m = self.f();
        s.camera_mount = self.pose3();
        s.tool = self.tool();
        s
    }

    pub fn command(&mut self) -> Command {
        let action = match self.0.gen_range(0..7) {
            0 => Action::Claim,
            1 => Action::Release,
            2 => Action::PillowMove(PillowMove {
                pillow: self.pillow_ref(),
                target: self.pose(),
                grasp_offset_m: [self.f(), self.f()],
                via: if self.b() { Some(self.pose()) } else { None },
                speed_percent: self.u(255) as u8,
            }),
            3 => Action::PillowDrag(PillowDrag {
                pillow: self.pillow_ref(),
                target: self.pose(),
                grasp_shift_m: self.f(),
                speed_percent: self.u(255) as u8,
            }),
            4 => Action::PointMove(PointMove {
                marker_in_robot: PointInRobot3 {
                    x_m: self.f(),
                    y_m: self.f(),
                    z_m: self.f(),
                },
                speed_percent: self.u(100) as u8,
            }),
            5 => Action::Park,
            _ => Action::Stop,
        };
        Command {
            sender: self.host(),
            sequence: self.u(u64::MAX),
            ttl_ms: self.u(u32::MAX as u64) as u32,
            action,
        }
    }
    pub fn heartbeat(&mut self) -> Heartbeat {
        Heartbeat {
            sender: self.host(),
            sequence: self.u(u64::MAX),
        }
    }
    pub fn hello(&mut self) -> Hello {
        Hello {
            protocol_version: self.u(u16::MAX as u64) as u16,
            robot: self.robot(),
            arm_model: self.s(),
            tool: self.tool(),
            site: self.site(),
            regions: Regions {
                pillow_height_m: self.f(),
                resolution_m: self.f(),
                accessible: self.vec(3, |g| g.polygon()),
                placeable: self.vec(3, |g| g.polygon()),
            },
            limits: EdgeLimits {
                speed_cap_percent: self.u(100) as u8,
                watchdog_timeout_ms: self.u(100_000) as u32,
                bed_clearance_m: self.f(),
            },
            owner: if self.b() { Some(self.host()) } else { None },
            software_version: self.s(),
        }
    }
    pub fn reject(&mut self) -> RejectReason {
        match self.0.gen_range(0..9) {
            0 => RejectReason::Busy {
                running_sequence: self.u(u64::MAX),
            },
            1 => RejectReason::NotOwner {
                owner: if self.b() { Some(self.host()) } else { None },
            },
            2 => RejectReason::Expired {
                ttl_ms: self.u(1000) as u32,
                waited_ms: self.u(100_000) as u32,
            },
            3 => RejectReason::OutsideRegion {
                what: self.s(),
                region: self.s(),
                x_m: self.f(),
                y_m: self.f(),
            },
            4 => RejectReason::Kinematics(self.s()),
            5 => RejectReason::BedClearance {
                z_m: self.f(),
                min_z_m: self.f(),
            },
            6 => RejectReason::SpeedCap {
                requested: self.u(255) as u8,
                cap: self.u(100) as u8,
            },
            7 => RejectReason::Invalid(self.s()),
            _ => RejectReason::NotReady(self.s()),
        }
    }
    pub fn status(&mut self) -> CommandStatus {
        let state = match self.0.gen_range(0..6) {
            0 => CommandState::Accepted,
            1 => CommandState::Rejected(self.reject()),
            2 => CommandState::Progress {
                step: self.u(100) as u16,
                of: self.u(100) as u16,
                what: self.s(),
            },
            3 => CommandState::Done,
            4 => CommandState::Failed(self.s()),
            _ => CommandState::Aborted(self.s()),
        };
        CommandStatus {
            sender: self.host(),
            sequence: self.u(u64::MAX),
            state,
        }
    }
    pub fn joints(&mut self) -> JointState {
        JointState {
            sequence: self.u(u64::MAX),
            joints_rad: [self.f(), self.f(), self.f(), self.f(), self.f(), self.f()],
            gripper: [
                GripperState::Open,
                GripperState::Closed,
                GripperState::Moving,
                GripperState::Unknown,
            ][self.0.gen_range(0..4)],
            moving: self.b(),
            executing: if self.b() { Some(self.u(u64::MAX)) } else { None },
        }
    }
    pub fn frame(&mut self) -> RgbdFrame {
        let w = self.u(6) as u32 + 1;
        let h = self.u(6) as u32 + 1;
        let n = (w * h) as usize;
        let color_encoding = if self.b() {
            ColorEncoding::Rgb8
        } else {
            ColorEncoding::Jpeg
        };
        let depth_encoding = if self.b() {
            DepthEncoding::U16Le
        } else {
            DepthEncoding::DeltaVarint
        };
        let depth: Vec<u16> = (0..n).map(|_| self.u(65535) as u16).collect();
        RgbdFrame {
            sequence: self.u(u64::MAX),
            capture_time_ns: self.u(u64::MAX),
            intrinsics: Intrinsics::d415_like(w, h),
            depth_scale_m: 0.001,
            color_encoding,
            color: (0..(if color_encoding == ColorEncoding::Rgb8 {
                3 * n
            } else {
                self.u(50) as usize
            }))
                .map(|_| self.u(255) as u8)
                .collect(),
            depth_encoding,
            depth: match depth_encoding {
                DepthEncoding::U16Le => depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
                DepthEncoding::DeltaVarint => depth_codec::compress(&depth),
            },
        }
    }
    pub fn capture(&mut self) -> CaptureRequest {
        CaptureRequest {
            request_id: self.u(u64::MAX),
            color_encoding: if self.b() {
                ColorEncoding::Rgb8
            } else {
                ColorEncoding::Jpeg
            },
            depth_encoding: if self.b() {
                DepthEncoding::U16Le
            } else {
                DepthEncoding::DeltaVarint
            },
        }
    }
    pub fn observation(&mut self) -> Observation {
        Observation {
            task_id: self.u(u64::MAX),
            iteration: self.u(1000) as u32,
            frame_sequence: self.u(u64::MAX),
            pillows: self.vec(4, |g| PillowEstimate {
                pillow_id: g.u(10) as u32,
                pose: g.pose(),
                size: g.size(),
                box_in_overhead: BoxPx {
                    centre_u_px: g.f32(),
                    centre_v_px: g.f32(),
                    width_px: g.f32(),
                    height_px: g.f32(),
                },
                confidence: g.f32(),
            }),
        }
    }
    pub fn task(&mut self) -> TaskRequest {
        TaskRequest {
            task_id: self.u(u64::MAX),
            goals: self.vec(4, |g| g.pose()),
            tolerance: Tolerance {
                position_m: self.f(),
                angle_rad: self.f(),
            },
            strategy: if self.b() {
                Strategy::Paper
            } else {
                Strategy::Default
            },
            max_actions_per_pillow: self.u(100) as u16,
            max_actions: self.u(1000) as u16,
        }
    }
    pub fn task_reply(&mut self) -> TaskReply {
        if self.b() {
            TaskReply::Accepted {
                task_id: self.u(u64::MAX),
            }
        } else {
            TaskReply::Rejected {
                task_id: self.u(u64::MAX),
                reason: self.s(),
            }
        }
    }
    pub fn progress(&mut self) -> TaskProgress {
        let state = match self.0.gen_range(0..4) {
            0 => TaskState::Running,
            1 => TaskState::Finished,
            2 => TaskState::Stopped(self.s()),
            _ => TaskState::Failed(self.s()),
        };
        TaskProgress {
            robot: self.robot(),
            task_id: self.u(u64::MAX),
            state,
            iteration: self.u(100) as u32,
            actions: self.u(100) as u32,
            pillows: self.vec(4, |g| PillowProgress {
                pillow_id: g.u(10) as u32,
                goal_index: if g.b() { Some(g.u(4) as u16) } else { None },
                estimate: if g.b() { Some(g.pose()) } else { None },
                outcome: [
                    PillowOutcome::Pending,
                    PillowOutcome::Placed,
                    PillowOutcome::Unreachable,
                    PillowOutcome::GaveUp,
                    PillowOutcome::Lost,
                ][g.0.gen_range(0..4)],
                actions: g.u(30) as u16,
            }),
            message: self.s(),
        }
    }
    pub fn kind(&mut self) -> PillowKind {
        PillowKind {
            name: self.s(),
            size: self.size(),
            color_rgb: [self.u(255) as u8, self.u(255) as u8, self.u(255) as u8],
        }
    }
    pub fn sim_reset(&mut self) -> SimReset {
        SimReset {
            scenario: Scenario {
                seed: self.u(u64::MAX),
                pillows: self.u(4) as u8,
                kinds: self.vec(3, |g| g.kind()),
                clutter: self.u(3) as u8,
                placement: if self.b() {
                    Placement::PaperProtocol
                } else {
                    Placement::Explicit {
                        starts: self.vec(4, |g| g.pose()),
                        goals: self.vec(4, |g| g.pose()),
                    }
                },
            },
        }
    }
    pub fn sim_reply(&mut self) -> SimResetReply {
        if self.b() {
            SimResetReply::Ready {
                starts: self.vec(4, |g| g.pose()),
                goals: self.vec(4, |g| g.pose()),
                kinds: self.vec(4, |g| g.kind()),
            }
        } else {
            SimResetReply::Invalid {
                field: self.s(),
                reason: self.s(),
            }
        }
    }
    pub fn truth(&mut self) -> Truth {
        Truth {
            sim_time_s: self.f(),
            pillows: self.vec(4, |g| TruePillow {
                pillow_id: g.u(10) as u32,
                kind: g.s(),
                pose: g.pose(),
                top_z_m: g.f(),
            }),
            robot_from_camera: self.pose3(),
            joints_rad: [self.f(), self.f(), self.f(), self.f(), self.f(), self.f()],
        }
    }
}

/// Applies `f` to one generated instance of every message type, encoded.
pub fn encoded_samples(seed: u64) -> Vec<(pillow_protocol::MessageKind, Vec<u8>)> {
    use pillow_protocol::{Message, encode};
    let mut g = G::new(seed);
    fn e<M: Message>(m: &M) -> (pillow_protocol::MessageKind, Vec<u8>) {
        (M::KIND, encode(m).unwrap())
    }
    vec![
        e(&g.hello()),
        e(&HelloRequest {}),
        e(&g.command()),
        e(&g.heartbeat()),
        e(&g.status()),
        e(&g.joints()),
        e(&g.frame()),
        e(&g.capture()),
        e(&g.observation()),
        e(&g.task()),
        e(&g.task_reply()),
        e(&g.progress()),
        e(&g.sim_reset()),
        e(&g.sim_reply()),
        e(&TruthRequest {}),
        e(&g.truth()),
    ]
}
