//! The robot's Modbus TCP server (port 5020), served by the twin with the robot's semantics.
//!
//! Holding registers hold the *last command given* (0-5 joint targets, 10-15 pose target,
//! 401/402 gripper speeds, ...); writing a trigger register starts a command that runs
//! asynchronously: 150 reads 1 while a Modbus-started command executes, 151 its result. Register
//! 110 stops only what Modbus started. Input registers hold the live state. Only functions 0x03,
//! 0x04 and 0x06 are served; anything else gets the Illegal Function exception, an address
//! outside the map Illegal Data Address. Signed values are sign-magnitude.

use crate::arm::Origin;
use crate::twin::Twin;
use niryo_one::kinematics::{Joints, forward, ik_pose, pose_from_xyz_rpy, xyz_rpy_from_pose};
use niryo_one::modbus::{
    CommandResult, holding, input, joints_to_registers, pose_to_registers, registers_to_joints,
    registers_to_pose,
};
use niryo_one::tool::Tool;
use std::future::{Ready, ready};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::net::TcpListener;
use tokio_modbus::prelude::{ExceptionCode, Request, Response};
use tokio_modbus::server::Service;
use tokio_modbus::server::tcp::{Server, accept_tcp_connection};

/// Registers 0..REGISTER_COUNT exist in both tables.
pub const REGISTER_COUNT: usize = 600;

/// Shared by every connection: the robot has one register table.
pub struct ModbusState {
    holding: Mutex<Vec<u16>>,
    twin: Arc<Twin>,
    /// Fast clock only: a command started since register 150 was last read, with register
    /// 151 as it was before it. The real robot's commands take real time, so a client polling
    /// 150 always sees one executing; on the fast clock a gripper command can start and end
    /// between two polls, and the client could not tell it from one never started (it would
    /// wait out its start grace). So the next read of 150 reports it executing, once.
    unobserved: Mutex<Option<niryo_one::modbus::CommandResult>>,
}

impl ModbusState {
    pub fn new(twin: Arc<Twin>) -> Arc<ModbusState> {
        let mut h = vec![0u16; REGISTER_COUNT];
        for (addr, v) in [
            (holding::GRIPPER_OPEN_SPEED, 500),
            (holding::GRIPPER_CLOSE_SPEED, 500),
        ] {
            if let Some(r) = h.get_mut(addr as usize) {
                *r = v;
            }
        }
        Arc::new(ModbusState {
            holding: Mutex::new(h),
            twin,
            unobserved: Mutex::new(None),
        })
    }

    fn holding(&self) -> std::sync::MutexGuard<'_, Vec<u16>> {
        self.holding.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn read_range(addr: u16, count: u16) -> Result<std::ops::Range<usize>, ExceptionCode> {
        let (start, end) = (addr as usize, addr as usize + count as usize);
        if count == 0 || count > 125 || end > REGISTER_COUNT {
            return Err(ExceptionCode::IllegalDataAddress);
        }
        Ok(start..end)
    }

    fn read_holding(&self, addr: u16, count: u16) -> Result<Vec<u16>, ExceptionCode> {
        let range = Self::read_range(addr, count)?;
        let (mut executing, mut result) = self.twin.with(|s| {
            (
                s.arm.modbus_executing() || s.settling(),
                s.arm.modbus_last_result(),
            )
        });
        if range.contains(&(holding::IS_EXECUTING as usize)) {
            let mut unobserved = self.unobserved.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(before) = unobserved.take() {
                executing = true;
                result = before;
            }
        }
        let table = self.holding();
        Ok(range
            .map(|a| match a as u16 {
                holding::IS_EXECUTING => executing as u16,
                holding::LAST_RESULT => result.to_u16(),
                _ => table.get(a).copied().unwrap_or(0),
            })
            .collect())
    }

    fn read_input(&self, addr: u16, count: u16) -> Result<Vec<u16>, ExceptionCode> {
        let range = Self::read_range(addr, count)?;
        let mut table = vec![0u16; REGISTER_COUNT];
        self.twin.with(|s| {
            let q = s.arm.joints();
            let pose = xyz_rpy_from_pose(&forward(&q));
            let put = |t: &mut Vec<u16>, base: u16, regs: &[u16]| {
                for (i, r) in regs.iter().enumerate() {
                    if let Some(slot) = t.get_mut(base as usize + i) {
                        *slot = *r;
                    }
                }
            };
            if let Ok(r) = joints_to_registers(&q.0) {
                put(&mut table, input::CURRENT_JOINTS_BASE, &r);
            }
            if let Ok(r) = pose_to_registers(&pose) {
                put(&mut table, input::CURRENT_POSE_BASE, &r);
            }
            put(&mut table, input::SELECTED_TOOL, &[s.arm.tool().robot_id()]);
            put(
                &mut table,
                input::LEARNING_MODE,
                &[s.arm.learning_mode() as u16, 0],
            );
            put(
                &mut table,
                input::MOTORS_CONNECTED,
                &[
                    1,
                    s.arm.calibration_needed() as u16,
                    s.arm.calibration_in_progress() as u16,
                    45,
                ],
            );
            put(&mut table, input::HARDWARE_VERSION, &[2]);
        });
        Ok(range.map(|a| table.get(a).copied().unwrap_or(0)).collect())
    }

    /// A started Modbus command's outcome is read from 150/151; nobody waits on it here.
    fn forget_when_done(&self, started: Result<u64, crate::arm::Outcome>, before: CommandResult) {
        if let Ok(id) = started {
            if !self.twin.realtime() {
                *self.unobserved.lock().unwrap_or_else(|p| p.into_inner()) = Some(before);
            }
            let twin = Arc::clone(&self.twin);
            tokio::spawn(async move {
                let _ = twin.wait_for(id).await;
            });
        }
    }

    fn write(&self, addr: u16, value: u16) -> Result<(), ExceptionCode> {
        if addr as usize >= REGISTER_COUNT {
            return Err(ExceptionCode::IllegalDataAddress);
        }
        let snapshot = {
            let mut table = self.holding();
            if let Some(r) = table.get_mut(addr as usize) {
                *r = value;
            }
            table.clone()
        };
        let before = self.twin.with(|s| s.arm.modbus_last_result());
        let regs6 = |base: u16| {
            let mut r = [0u16; 6];
            for (i, slot) in r.iter_mut().enumerate() {
                *slot = snapshot.get(base as usize + i).copied().unwrap_or(0);
            }
            r
        };
        match addr {
            holding::MOVE_JOINTS => {
                let q = Joints(registers_to_joints(&regs6(holding::JOINT_TARGET_BASE)));
                let started = self.twin.with(|s| s.arm.start_move(Origin::Modbus, q));
                self.forget_when_done(started, before);
            }
            holding::MOVE_POSE => {
                let target = pose_from_xyz_rpy(&registers_to_pose(&regs6(holding::POSE_TARGET_BASE)));
                let started = self.twin.with(|s| match ik_pose(&target, &s.arm.joints()) {
                    Ok(q) => s.arm.start_move(Origin::Modbus, q),
                    Err(e) => s
                        .arm
                        .start_move(Origin::Modbus, Joints([f64::NAN; 6]))
                        .map_err(|_| crate::arm::Outcome::Rejected(format!("no IK solution: {e}"))),
                });
                self.forget_when_done(started, before);
            }
            holding::STOP => self.twin.with(|s| s.arm.stop_modbus_command()),
            holding::LEARNING_MODE => {
                let _ = self.twin.with(|s| s.arm.set_learning_mode(value != 0));
            }
            holding::CALIBRATION_REQUEST => self.twin.with(|s| s.arm.request_new_calibration()),
            holding::CALIBRATION_START_AUTO | holding::CALIBRATION_START_MANUAL => {
                let started = self.twin.with(|s| s.arm.start_calibration(Origin::Modbus));
                self.forget_when_done(started, before);
            }
            holding::SELECT_TOOL => {
                if let Some(tool) = Tool::from_robot_id(value) {
                    let _ = self.twin.with(|s| s.arm.select_tool(tool));
                }
            }
            holding::OPEN_GRIPPER | holding::CLOSE_GRIPPER => {
                let close = addr == holding::CLOSE_GRIPPER;
                let speed_reg = if close {
                    holding::GRIPPER_CLOSE_SPEED
                } else {
                    holding::GRIPPER_OPEN_SPEED
                };
                let speed = snapshot.get(speed_reg as usize).copied().unwrap_or(500);
                let tool = Tool::from_robot_id(value).unwrap_or(Tool::None);
                let started = self
                    .twin
                    .with(|s| s.arm.start_gripper(Origin::Modbus, tool, close, speed));
                self.forget_when_done(started, before);
            }
            _ => {}
        }
        Ok(())
    }
}

/// One connection's view of the shared register table.
#[derive(Clone)]
pub struct ModbusService(Arc<ModbusState>);

impl Service for ModbusService {
    type Request = Request<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = Ready<Result<Response, ExceptionCode>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let state = &self.0;
        ready(match req {
            Request::ReadHoldingRegisters(addr, count) => state
                .read_holding(addr, count)
                .map(Response::ReadHoldingRegisters),
            Request::ReadInputRegisters(addr, count) => {
                state.read_input(addr, count).map(Response::ReadInputRegisters)
            }
            Request::WriteSingleRegister(addr, value) => state
                .write(addr, value)
                .map(|()| Response::WriteSingleRegister(addr, value)),
            _ => Err(ExceptionCode::IllegalFunction),
        })
    }
}

/// Serves Modbus TCP on `listener` until the task is dropped.
pub async fn serve(listener: TcpListener, state: Arc<ModbusState>) -> std::io::Result<()> {
    let server = Server::new(listener);
    let new_service = |_addr: SocketAddr| Ok(Some(ModbusService(Arc::clone(&state))));
    let on_connected = |stream, addr| {
        let svc = new_service;
        async move { accept_tcp_connection(stream, addr, svc) }
    };
    server
        .serve(&on_connected, |e| tracing::debug!("Modbus connection error: {e}"))
        .await
}
