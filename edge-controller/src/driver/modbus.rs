//! The client side of the Niryo One's Modbus TCP server (port 5020): the stoppable command path.
//!
//! [`ModbusLink`] is one connection with timeouts, reconnection with backoff and typed errors
//! (only functions 0x03, 0x04 and the single-register write 0x06 are used: the robot accepts no
//! multi-register write). [`NiryoModbus`] puts the register map of `niryo_one::modbus` on top:
//! joint targets into holding registers 0-5 then register 100, the gripper through 500 / 401 /
//! 402 / 510 / 511, calibration through 310-312, learning mode through 300, completion and
//! result from 150 / 151, live joints from input registers 0-5, stop through 110. All values are
//! sign-magnitude. Only this module touches the Modbus sockets.

use super::{Backoff, DriverError, Link, Timeouts, connect_with_backoff};
use niryo_one::kinematics::Joints;
use niryo_one::modbus::{CommandResult, holding, input, joints_to_registers, registers_to_joints};
use niryo_one::tool::Tool;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::time::Instant;
use tokio_modbus::client::{Context, Reader, Writer};

/// Modbus allows at most this many registers per read.
pub const MAX_READ_REGISTERS: u16 = 125;

/// One Modbus TCP connection to the robot. Connects lazily; a call cut off in the middle (its
/// future dropped, a timeout, a transport error) leaves the link marked so that the next call
/// reconnects instead of reading a stale response.
pub struct ModbusLink {
    addr: SocketAddr,
    timeouts: Timeouts,
    backoff: Backoff,
    context: Option<Context>,
    in_call: bool,
}

impl std::fmt::Debug for ModbusLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModbusLink")
            .field("addr", &self.addr)
            .field("connected", &self.context.is_some())
            .finish()
    }
}

/// Whether a failed write may be sent again: a target register may, a trigger may not (the
/// robot may have started the command before the link failed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Retry {
    Idempotent,
    Never,
}

impl ModbusLink {
    pub fn new(addr: SocketAddr, timeouts: Timeouts, backoff: Backoff) -> ModbusLink {
        ModbusLink {
            addr,
            timeouts,
            backoff,
            context: None,
            in_call: false,
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Connects now (with backoff) if not connected.
    pub async fn connect(&mut self) -> Result<(), DriverError> {
        if self.in_call {
            // A previous call was cut off: its response may still arrive on this connection.
            self.context = None;
            self.in_call = false;
        }
        if self.context.is_none() {
            let stream = connect_with_backoff(Link::Modbus, self.addr, &self.timeouts, &self.backoff).await?;
            self.context = Some(tokio_modbus::client::tcp::attach(stream));
            tracing::debug!(addr = %self.addr, "connected to the robot's Modbus server");
        }
        Ok(())
    }

    /// Reads `count` holding registers from `register` (function 0x03).
    pub async fn read_holding(&mut self, register: u16, count: u16) -> Result<Vec<u16>, DriverError> {
        self.read(Table::Holding, register, count).await
    }

    /// Reads `count` input registers from `register` (function 0x04).
    pub async fn read_input(&mut self, register: u16, count: u16) -> Result<Vec<u16>, DriverError> {
        self.read(Table::Input, register, count).await
    }

    async fn read(&mut self, table: Table, register: u16, count: u16) -> Result<Vec<u16>, DriverError> {
        if count == 0 || count > MAX_READ_REGISTERS {
            return Err(DriverError::NotReady(format!(
                "a Modbus read of {count} registers is not possible (1..={MAX_READ_REGISTERS})"
            )));
        }
        // Reads are idempotent: one retry on a fresh connection when the link fails.
        let first = self.read_once(table, register, count).await;
        let values = match first {
            Err(e) if e.is_link_failure() => {
                tracing::debug!("retrying a Modbus read on a fresh connection after: {e}");
                self.read_once(table, register, count).await?
            }
            other => other?,
        };
        if values.len() != usize::from(count) {
            return Err(DriverError::Unparsable {
                request: format!("{} of {count} registers at {register}", table.operation()),
                raw: format!("{values:?}"),
            });
        }
        Ok(values)
    }

    async fn read_once(&mut self, table: Table, register: u16, count: u16) -> Result<Vec<u16>, DriverError> {
        self.connect().await?;
        let timeout = self.timeouts.answer;
        let Some(context) = self.context.as_mut() else {
            return Err(self.not_connected(table.operation()));
        };
        self.in_call = true;
        let call = async {
            match table {
                Table::Holding => context.read_holding_registers(register, count).await,
                Table::Input => context.read_input_registers(register, count).await,
            }
        };
        let outcome = tokio::time::timeout(timeout, call).await;
        self.finish_call(outcome, table.operation(), register)
    }

    /// Writes one holding register (function 0x06).
    pub async fn write(&mut self, register: u16, value: u16, retry: Retry) -> Result<(), DriverError> {
        let first = self.write_once(register, value).await;
        match first {
            Err(e) if retry == Retry::Idempotent && e.is_link_failure() => {
                tracing::debug!("retrying a Modbus write on a fresh connection after: {e}");
                self.write_once(register, value).await
            }
            other => other,
        }
    }

    async fn write_once(&mut self, register: u16, value: u16) -> Result<(), DriverError> {
        const OPERATION: &str = "write single register (0x06)";
        self.connect().await?;
        let timeout = self.timeouts.answer;
        let Some(context) = self.context.as_mut() else {
            return Err(self.not_connected(OPERATION));
        };
        self.in_call = true;
        let outcome = tokio::time::timeout(timeout, context.write_single_register(register, value)).await;
        self.finish_call(outcome, OPERATION, register)
    }

    fn not_connected(&self, operation: &str) -> DriverError {
        DriverError::Io {
            link: Link::Modbus,
            request: operation.to_owned(),
            reason: "not connected".to_owned(),
        }
    }

    /// Turns a call's outcome into the typed result and the link's next state.
    fn finish_call<T>(
        &mut self,
        outcome: Result<tokio_modbus::Result<T>, tokio::time::error::Elapsed>,
        operation: &'static str,
        register: u16,
    ) -> Result<T, DriverError> {
        self.in_call = false;
        match outcome {
            Ok(Ok(Ok(value))) => Ok(value),
            Ok(Ok(Err(exception))) => Err(DriverError::ModbusException {
                operation,
                register,
                exception: format!("{exception:?}"),
            }),
            Ok(Err(e)) => {
                self.context = None;
                Err(DriverError::Io {
                    link: Link::Modbus,
                    request: format!("{operation} at register {register}"),
                    reason: e.to_string(),
                })
            }
            Err(_) => {
                self.context = None;
                Err(DriverError::AnswerTimeout {
                    request: format!("Modbus {operation} at register {register}"),
                    timeout_ms: self.timeouts.answer.as_millis() as u64,
                    partial: String::new(),
                })
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Table {
    Holding,
    Input,
}

impl Table {
    fn operation(self) -> &'static str {
        match self {
            Table::Holding => "read holding registers (0x03)",
            Table::Input => "read input registers (0x04)",
        }
    }
}

/// How a Modbus-started command is awaited.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandTiming {
    /// Interval between polls of registers 150/151.
    pub poll: Duration,
    /// How long a command that was never seen executing may take to show in 150/151 before
    /// register 151 is taken as its result (151 holds the *previous* result until then).
    pub start_grace: Duration,
    /// Moves: the robot gives up after 15 s; this is the edge's own limit.
    pub move_timeout: Duration,
    pub gripper_timeout: Duration,
    pub calibration_timeout: Duration,
}

impl Default for CommandTiming {
    fn default() -> Self {
        CommandTiming {
            poll: Duration::from_millis(20),
            start_grace: Duration::from_millis(300),
            move_timeout: Duration::from_secs(20),
            gripper_timeout: Duration::from_secs(5),
            calibration_timeout: Duration::from_secs(60),
        }
    }
}

/// Two joint register sets are "the same place" within this many mrad.
const AT_TARGET_MRAD: i32 = 2;

/// The robot's Modbus register map over one link.
#[derive(Debug)]
pub struct NiryoModbus {
    link: ModbusLink,
    timing: CommandTiming,
}

impl NiryoModbus {
    pub fn new(link: ModbusLink, timing: CommandTiming) -> NiryoModbus {
        NiryoModbus { link, timing }
    }

    pub fn link(&mut self) -> &mut ModbusLink {
        &mut self.link
    }

    /// The current joints (input registers 0-5).
    pub async fn current_joints(&mut self) -> Result<Joints, DriverError> {
        let registers = self.current_joint_registers().await?;
        Ok(Joints(registers_to_joints(&registers)))
    }

    async fn current_joint_registers(&mut self) -> Result<[u16; 6], DriverError> {
        let values = self.link.read_input(input::CURRENT_JOINTS_BASE, 6).await?;
        six(&values, "input registers 0-5")
    }

    /// Holding registers 150 (executing) and 151 (last result).
    pub async fn command_state(&mut self) -> Result<(bool, u16), DriverError> {
        let values = self.link.read_holding(holding::IS_EXECUTING, 2).await?;
        match values.as_slice() {
            [executing, result] => Ok((*executing != 0, *result)),
            _ => Err(DriverError::Unparsable {
                request: "holding registers 150-151".to_owned(),
                raw: format!("{values:?}"),
            }),
        }
    }

    /// Writes the joint targets (registers 0-5, one single-register write each) and starts
    /// the move (register 100). Returns the target registers as written and register 151 as
    /// it was just before the start.
    pub async fn start_joint_move(&mut self, target: &Joints) -> Result<([u16; 6], u16), DriverError> {
        let registers = joints_to_registers(&target.0).map_err(|source| DriverError::Range {
            what: format!("joint target {:?}", target.0),
            source,
        })?;
        for (offset, value) in (0u16..).zip(registers) {
            self.link
                .write(holding::JOINT_TARGET_BASE + offset, value, Retry::Idempotent)
                .await?;
        }
        let (_, before) = self.command_state().await?;
        self.link.write(holding::MOVE_JOINTS, 1, Retry::Never).await?;
        Ok((registers, before))
    }

    /// A joint move to `target`, awaited to its end.
    pub async fn move_joints(&mut self, target: &Joints) -> Result<(), DriverError> {
        let (registers, before) = self.start_joint_move(target).await?;
        self.wait_for_command(
            "joint move (Modbus 100)",
            before,
            Some(registers),
            self.timing.move_timeout,
        )
        .await
    }

    /// Register 110: stops the command that Modbus started (a move from port 40001 is not
    /// affected: the robot's own rule).
    pub async fn stop(&mut self) -> Result<(), DriverError> {
        self.link.write(holding::STOP, 1, Retry::Idempotent).await
    }

    /// Register 500: selects the tool by its robot-side id.
    pub async fn select_tool(&mut self, tool: Tool) -> Result<(), DriverError> {
        self.link
            .write(holding::SELECT_TOOL, tool.robot_id(), Retry::Idempotent)
            .await
    }

    /// Input register 200: the selected tool.
    pub async fn selected_tool(&mut self) -> Result<Option<Tool>, DriverError> {
        let values = self.link.read_input(input::SELECTED_TOOL, 1).await?;
        Ok(values.first().copied().and_then(Tool::from_robot_id))
    }

    /// Registers 401 / 402: gripper open and close speeds (100..=1000).
    pub async fn set_gripper_speeds(&mut self, open: u16, close: u16) -> Result<(), DriverError> {
        self.link
            .write(holding::GRIPPER_OPEN_SPEED, open, Retry::Idempotent)
            .await?;
        self.link
            .write(holding::GRIPPER_CLOSE_SPEED, close, Retry::Idempotent)
            .await
    }

    /// Registers 510 / 511 with the tool's id: opens or closes the gripper, awaited to its end.
    pub async fn gripper(&mut self, tool: Tool, close: bool) -> Result<(), DriverError> {
        let (register, operation) = if close {
            (holding::CLOSE_GRIPPER, "close gripper (Modbus 511)")
        } else {
            (holding::OPEN_GRIPPER, "open gripper (Modbus 510)")
        };
        let (_, before) = self.command_state().await?;
        self.link.write(register, tool.robot_id(), Retry::Never).await?;
        self.wait_for_command(operation, before, None, self.timing.gripper_timeout)
            .await
    }

    /// Register 300: learning mode on (torque off) or off.
    pub async fn set_learning_mode(&mut self, on: bool) -> Result<(), DriverError> {
        self.link
            .write(holding::LEARNING_MODE, u16::from(on), Retry::Idempotent)
            .await
    }

    /// Input register 300.
    pub async fn learning_mode(&mut self) -> Result<bool, DriverError> {
        let values = self.link.read_input(input::LEARNING_MODE, 1).await?;
        Ok(values.first().is_some_and(|v| *v != 0))
    }

    /// Input registers 401 / 402: (calibration needed, calibration in progress).
    pub async fn calibration_state(&mut self) -> Result<(bool, bool), DriverError> {
        let values = self.link.read_input(input::CALIBRATION_NEEDED, 2).await?;
        match values.as_slice() {
            [needed, running] => Ok((*needed != 0, *running != 0)),
            _ => Err(DriverError::Unparsable {
                request: "input registers 401-402".to_owned(),
                raw: format!("{values:?}"),
            }),
        }
    }

    /// Input register 400: the motors' connection is up.
    pub async fn motors_connected(&mut self) -> Result<bool, DriverError> {
        let values = self.link.read_input(input::MOTORS_CONNECTED, 1).await?;
        Ok(values.first().is_some_and(|v| *v != 0))
    }

    /// Register 310: asks for a new calibration (the motors then need calibrating).
    pub async fn request_new_calibration(&mut self) -> Result<(), DriverError> {
        self.link
            .write(holding::CALIBRATION_REQUEST, 1, Retry::Never)
            .await
    }

    /// Register 311 (auto) or 312 (manual): calibrates, awaited until the robot reports the
    /// motors calibrated (input registers 401 / 402 both 0).
    pub async fn calibrate(&mut self, manual: bool) -> Result<(), DriverError> {
        let register = if manual {
            holding::CALIBRATION_START_MANUAL
        } else {
            holding::CALIBRATION_START_AUTO
        };
        self.link.write(register, 1, Retry::Never).await?;
        let deadline = Instant::now() + self.timing.calibration_timeout;
        loop {
            tokio::time::sleep(self.timing.poll.max(Duration::from_millis(50))).await;
            let (needed, running) = self.calibration_state().await?;
            if !needed && !running {
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(DriverError::CompletionTimeout {
                    operation: format!("calibration (Modbus {register})"),
                    timeout_ms: self.timing.calibration_timeout.as_millis() as u64,
                });
            }
        }
    }

    /// Polls 150/151 until the command just started has ended; `Ok` on success, the robot's
    /// result otherwise.
    ///
    /// Register 151 holds the *previous* command's result (`before`) until this one ends. The
    /// command has ended when it has been seen executing (150 = 1) and 150 is back to 0, or
    /// when 151 changed without it being seen (it ended between two polls, or was rejected at
    /// once). When 151 still reads `before`, a move that already stands at its target with
    /// result 1 has succeeded; anything else waits `start_grace` for the command to show,
    /// then takes 151 as its result (a success that never moved the arm is an error).
    async fn wait_for_command(
        &mut self,
        operation: &str,
        before: u16,
        target_registers: Option<[u16; 6]>,
        timeout: Duration,
    ) -> Result<(), DriverError> {
        let started = Instant::now();
        let deadline = started + timeout;
        let mut seen_executing = false;
        loop {
            let (executing, result) = self.command_state().await?;
            if executing {
                seen_executing = true;
            } else if seen_executing || result != before {
                return command_result(operation, result);
            } else {
                let grace_over = started.elapsed() >= self.timing.start_grace;
                match target_registers {
                    Some(target) if result == CommandResult::Success.to_u16() => {
                        if at_target(&self.current_joint_registers().await?, &target) {
                            return Ok(());
                        }
                        if grace_over {
                            return Err(DriverError::NotReady(format!(
                                "{operation} was not started by the robot: register 150 never showed it and the arm is not at its target"
                            )));
                        }
                    }
                    _ if grace_over => return command_result(operation, result),
                    _ => {}
                }
            }
            if Instant::now() >= deadline {
                return Err(DriverError::CompletionTimeout {
                    operation: operation.to_owned(),
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            tokio::time::sleep(self.timing.poll).await;
        }
    }
}

fn six(values: &[u16], what: &str) -> Result<[u16; 6], DriverError> {
    <[u16; 6]>::try_from(values).map_err(|_| DriverError::Unparsable {
        request: what.to_owned(),
        raw: format!("{values:?}"),
    })
}

fn at_target(current: &[u16; 6], target: &[u16; 6]) -> bool {
    current.iter().zip(target).all(|(c, t)| {
        let (c, t) = (niryo_one::modbus::decode_sm(*c), niryo_one::modbus::decode_sm(*t));
        (c - t).abs() <= AT_TARGET_MRAD
    })
}

/// Register 151's value as the command's result.
fn command_result(operation: &str, code: u16) -> Result<(), DriverError> {
    match CommandResult::from_u16(code) {
        Some(CommandResult::Success) => Ok(()),
        Some(result) => Err(DriverError::CommandFailed {
            operation: operation.to_owned(),
            result,
            code,
        }),
        None => Err(DriverError::Unparsable {
            request: format!("the result of {operation} (holding register 151)"),
            raw: code.to_string(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use niryo_one::modbus::encode_sm;

    #[test]
    fn results_map_to_typed_errors() {
        assert!(command_result("m", 1).is_ok());
        for (code, result) in [
            (2, CommandResult::Rejected),
            (3, CommandResult::Aborted),
            (4, CommandResult::Cancelled),
            (6, CommandResult::Timeout),
        ] {
            let err = command_result("m", code).unwrap_err();
            assert_eq!(
                err,
                DriverError::CommandFailed {
                    operation: "m".into(),
                    result,
                    code
                }
            );
        }
        // result 0 (none yet) is not success either
        assert!(command_result("m", 0).is_err());
        let err = command_result("m", 99).unwrap_err();
        assert!(err.to_string().contains("99"), "{err}");
    }

    #[test]
    fn at_target_uses_sign_magnitude() {
        let a = [encode_sm(-5).unwrap(), 0, 0, 0, 0, 0];
        let b = [encode_sm(-4).unwrap(), 0, 0, 0, 0, 0];
        assert!(at_target(&a, &b));
        let c = [encode_sm(5).unwrap(), 0, 0, 0, 0, 0];
        assert!(!at_target(&a, &c), "-5 and +5 mrad are 10 apart, not 32768");
        assert!(six(&[1, 2, 3], "x").is_err());
    }
}
