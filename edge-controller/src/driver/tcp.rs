//! The client side of the Niryo One 2.x TCP server (port 40001): hardware status, tool checks,
//! learning mode, velocity and the other queries Modbus lacks.
//!
//! The wire has no terminator and no length prefix, and the robot reads a request with a single
//! `recv(512)`, so this client keeps exactly **one request in flight** and reassembles the
//! answer with `niryo_one::tcp::AnswerParser`, which knows what the awaited answer looks like:
//! answers split over several segments, the long `NAME:OK,<len>,<payload>` form and every
//! error shape of `niryo-one.md` §1. An answer whose end cannot be seen (a KO reason, a
//! trailing float) is complete after a short quiet time. Connects and answers have timeouts; a
//! timed-out or garbled exchange drops the connection (a late answer must never be read as the
//! next request's), and the next request reconnects with backoff. Only this module touches the
//! TCP socket.

use super::{Backoff, DriverError, Link, Timeouts, connect_with_backoff};
use niryo_one::tcp::{Answer, AnswerParser, AnswerShape, CalibrateMode, Feed, HardwareStatus, Request};
use niryo_one::tool::Tool;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::Instant;

/// Moves and gripper actions answer only when they have finished; the robot cancels a move
/// after 15 s, so its answer comes within this.
pub const MOTION_ANSWER_TIMEOUT: Duration = Duration::from_secs(20);
/// CALIBRATE blocks until calibration ends (up to ~40 s on the robot).
pub const CALIBRATION_ANSWER_TIMEOUT: Duration = Duration::from_secs(60);

/// A client of the robot's 2.x TCP server. Connects lazily.
#[derive(Debug)]
pub struct TcpClient {
    addr: SocketAddr,
    timeouts: Timeouts,
    backoff: Backoff,
    stream: Option<TcpStream>,
}

impl TcpClient {
    pub fn new(addr: SocketAddr, timeouts: Timeouts, backoff: Backoff) -> TcpClient {
        TcpClient {
            addr,
            timeouts,
            backoff,
            stream: None,
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn is_connected(&self) -> bool {
        self.stream.is_some()
    }

    /// Connects now (with backoff) if not connected.
    pub async fn connect(&mut self) -> Result<(), DriverError> {
        if self.stream.is_none() {
            let stream = connect_with_backoff(Link::Tcp, self.addr, &self.timeouts, &self.backoff).await?;
            tracing::debug!(addr = %self.addr, "connected to the robot's TCP server");
            self.stream = Some(stream);
        }
        Ok(())
    }

    /// Drops the connection; the next request reconnects.
    pub fn disconnect(&mut self) {
        self.stream = None;
    }

    /// Sends `request` and returns the robot's answer, OK or KO, as parsed (a KO is not an
    /// error here: see [`TcpClient::request_ok`]). Queries are retried once on a fresh
    /// connection when the link fails; commands are not (the robot may have acted on them).
    pub async fn request(&mut self, request: &Request) -> Result<Answer, DriverError> {
        let timeout = match request {
            Request::Calibrate(_) => CALIBRATION_ANSWER_TIMEOUT,
            Request::MoveJoints(_)
            | Request::MovePose(_)
            | Request::ShiftPose(..)
            | Request::OpenGripper(..)
            | Request::CloseGripper(..) => MOTION_ANSWER_TIMEOUT,
            _ => self.timeouts.answer,
        };
        let is_query = matches!(
            request,
            Request::GetJoints
                | Request::GetPose
                | Request::GetHardwareStatus
                | Request::GetLearningMode
                | Request::GetCurrentToolId
        );
        let text = request.to_wire();
        let first = self
            .exchange(&text, AnswerParser::for_request(request), timeout)
            .await;
        match first {
            Err(e) if is_query && e.is_link_failure() => {
                tracing::debug!("retrying `{text}` on a fresh connection after: {e}");
                self.exchange(&text, AnswerParser::for_request(request), timeout)
                    .await
            }
            other => other,
        }
    }

    /// Sends `request` and returns its OK answer; a KO becomes [`DriverError::Refused`] with the
    /// robot's reason.
    pub async fn request_ok(&mut self, request: &Request) -> Result<Answer, DriverError> {
        let answer = self.request(request).await?;
        match answer {
            Answer::Ko { reason, .. } => Err(DriverError::Refused {
                request: request.to_wire(),
                reason,
            }),
            ok => Ok(ok),
        }
    }

    /// Sends raw `text` and reads one answer named `expected_name` of `shape` (for commands
    /// this crate has no [`Request`] for, such as the long-answer queries, and for tests).
    pub async fn request_raw(
        &mut self,
        text: &str,
        expected_name: &str,
        shape: AnswerShape,
        timeout: Duration,
    ) -> Result<Answer, DriverError> {
        self.exchange(text, AnswerParser::new(expected_name, shape), timeout)
            .await
    }

    /// One request in flight: write, then read until the parser has a whole answer.
    async fn exchange(
        &mut self,
        text: &str,
        mut parser: AnswerParser,
        timeout: Duration,
    ) -> Result<Answer, DriverError> {
        self.connect().await?;
        let io_error = |reason: String| DriverError::Io {
            link: Link::Tcp,
            request: text.to_owned(),
            reason,
        };
        let Some(stream) = self.stream.as_mut() else {
            return Err(io_error("not connected".to_owned()));
        };
        discard_stale_bytes(stream);
        if let Err(e) = stream.write_all(text.as_bytes()).await {
            self.stream = None;
            return Err(io_error(e.to_string()));
        }
        let result = read_answer(stream, text, &mut parser, timeout, self.timeouts.quiet).await;
        if result.is_err() {
            // The stream is in an unknown state: a late or partial answer must not be read as
            // the next request's.
            self.stream = None;
        }
        result
    }

    // Typed requests: each returns the value the robot reported, or the robot's refusal.

    pub async fn hardware_status(&mut self) -> Result<HardwareStatus, DriverError> {
        let request = Request::GetHardwareStatus;
        let answer = self.request_ok(&request).await?;
        answer
            .hardware_status()
            .map_err(|_| unparsable(&request, &answer))
    }

    pub async fn current_tool(&mut self) -> Result<Tool, DriverError> {
        let request = Request::GetCurrentToolId;
        let answer = self.request_ok(&request).await?;
        answer.tool().map_err(|_| unparsable(&request, &answer))
    }

    pub async fn learning_mode(&mut self) -> Result<bool, DriverError> {
        let request = Request::GetLearningMode;
        let answer = self.request_ok(&request).await?;
        answer.bool_value().map_err(|_| unparsable(&request, &answer))
    }

    pub async fn joints(&mut self) -> Result<[f64; 6], DriverError> {
        let request = Request::GetJoints;
        let answer = self.request_ok(&request).await?;
        answer.floats::<6>().map_err(|_| unparsable(&request, &answer))
    }

    /// tool_link pose in base_link: x, y, z (m), roll, pitch, yaw (rad).
    pub async fn pose(&mut self) -> Result<[f64; 6], DriverError> {
        let request = Request::GetPose;
        let answer = self.request_ok(&request).await?;
        answer.floats::<6>().map_err(|_| unparsable(&request, &answer))
    }

    pub async fn set_learning_mode(&mut self, on: bool) -> Result<(), DriverError> {
        self.request_ok(&Request::SetLearningMode(on)).await.map(drop)
    }

    pub async fn set_arm_max_velocity(&mut self, percent: u8) -> Result<(), DriverError> {
        self.request_ok(&Request::SetArmMaxVelocity(percent))
            .await
            .map(drop)
    }

    pub async fn calibrate(&mut self, mode: CalibrateMode) -> Result<(), DriverError> {
        self.request_ok(&Request::Calibrate(mode)).await.map(drop)
    }

    pub async fn change_tool(&mut self, tool: Tool) -> Result<(), DriverError> {
        self.request_ok(&Request::ChangeTool(tool)).await.map(drop)
    }

    /// A blocking joint move through port 40001. It cannot be stopped from here: the edge
    /// moves through Modbus; this exists for conformance and diagnostics.
    pub async fn move_joints(&mut self, joints_rad: [f64; 6]) -> Result<(), DriverError> {
        self.request_ok(&Request::MoveJoints(joints_rad)).await.map(drop)
    }

    /// A blocking pose move through port 40001 (not stoppable; diagnostics only).
    pub async fn move_pose(&mut self, xyz_rpy: [f64; 6]) -> Result<(), DriverError> {
        self.request_ok(&Request::MovePose(xyz_rpy)).await.map(drop)
    }

    pub async fn open_gripper(&mut self, tool: Tool, speed: u16) -> Result<(), DriverError> {
        self.request_ok(&Request::OpenGripper(tool, speed))
            .await
            .map(drop)
    }

    pub async fn close_gripper(&mut self, tool: Tool, speed: u16) -> Result<(), DriverError> {
        self.request_ok(&Request::CloseGripper(tool, speed))
            .await
            .map(drop)
    }
}

fn unparsable(request: &Request, answer: &Answer) -> DriverError {
    DriverError::Unparsable {
        request: request.to_wire(),
        raw: answer.to_wire(),
    }
}

/// Bytes waiting before a request is sent belong to no request (a server quirk, or an answer
/// that came after its request was given up): drop them so they are not read as this
/// request's answer.
fn discard_stale_bytes(stream: &mut TcpStream) {
    let mut scratch = [0u8; 512];
    let mut total = 0usize;
    while let Ok(n) = stream.try_read(&mut scratch) {
        if n == 0 {
            break;
        }
        total += n;
        if total > 1 << 20 {
            break;
        }
    }
    if total > 0 {
        tracing::warn!(bytes = total, "discarded stale bytes from the robot's TCP server");
    }
}

/// Reads until `parser` holds a whole answer, the deadline passes, or the peer closes.
async fn read_answer(
    stream: &mut TcpStream,
    request: &str,
    parser: &mut AnswerParser,
    timeout: Duration,
    quiet: Duration,
) -> Result<Answer, DriverError> {
    let deadline = Instant::now() + timeout;
    let mut buf = vec![0u8; 4096];
    // Set when the bytes so far are a whole answer unless more follow.
    let mut provisional = false;
    loop {
        let now = Instant::now();
        let wait_until = if provisional {
            (now + quiet).min(deadline)
        } else {
            deadline
        };
        let read = tokio::time::timeout_at(wait_until, stream.read(&mut buf)).await;
        let n = match read {
            Err(_) if provisional => {
                return parser.finish_on_quiet().ok_or_else(|| DriverError::Unparsable {
                    request: request.to_owned(),
                    raw: String::from_utf8_lossy(parser.buffered()).into_owned(),
                });
            }
            Err(_) => {
                return Err(DriverError::AnswerTimeout {
                    request: request.to_owned(),
                    timeout_ms: timeout.as_millis() as u64,
                    partial: String::from_utf8_lossy(parser.buffered()).into_owned(),
                });
            }
            Ok(Err(e)) => {
                return Err(DriverError::Io {
                    link: Link::Tcp,
                    request: request.to_owned(),
                    reason: e.to_string(),
                });
            }
            Ok(Ok(0)) => {
                // The server closed: what arrived may still be a whole answer.
                if let Some(answer) = parser.finish_on_quiet() {
                    return Ok(answer);
                }
                return Err(DriverError::Io {
                    link: Link::Tcp,
                    request: request.to_owned(),
                    reason: format!(
                        "the robot closed the connection (received {:?})",
                        String::from_utf8_lossy(parser.buffered())
                    ),
                });
            }
            Ok(Ok(n)) => n,
        };
        match parser.feed(buf.get(..n).unwrap_or_default()) {
            Feed::Complete(answer) => return Ok(answer),
            Feed::CompleteIfQuiet(_) => provisional = true,
            Feed::Incomplete => provisional = false,
            Feed::Error(raw) => {
                return Err(DriverError::Unparsable {
                    request: request.to_owned(),
                    raw,
                });
            }
        }
    }
}
