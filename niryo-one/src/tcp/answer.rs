//! Answers: the server writes them with [`Answer::to_wire`]; the client reassembles them from
//! TCP segments with [`AnswerParser`]. The parser is fed untrusted bytes: it never panics and
//! bounds what it buffers.

use super::format_float;
use super::hardware_status::{HardwareStatus, split_top_level};
use crate::tool::Tool;

/// A non-long answer may not grow beyond this many bytes.
pub const MAX_ANSWER_BYTES: usize = 1 << 20;
/// A long answer's announced payload may not exceed this many bytes.
pub const MAX_LONG_PAYLOAD_BYTES: usize = 16 << 20;

/// An answer of the robot's TCP server.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// `NAME:OK` or `NAME:OK,d1,d2,...`. For GET_HARDWARE_STATUS the data are the 11
    /// top-level fields, lists still in their brackets.
    Ok { name: String, data: Vec<String> },
    /// `NAME:OK,<len>,<payload>`: `len` is the payload's byte count.
    Long { name: String, payload: String },
    /// `NAME:KO,reason`, `NAME:KO,"reason"` or `NAME: KO,"reason"`. For the robot's
    /// "Incorrect command format." answer the name is the whole request text.
    Ko {
        name: String,
        reason: String,
        /// The reason is in double quotes on the wire.
        quoted: bool,
        /// A space follows the colon (the robot's "Unknown command" answer).
        space_after_colon: bool,
    },
}

impl Answer {
    /// `NAME:OK` with no data.
    pub fn ok(name: impl Into<String>) -> Answer {
        Answer::Ok {
            name: name.into(),
            data: Vec::new(),
        }
    }

    /// `NAME:OK,v1,...` with floats written as the robot writes them.
    pub fn ok_floats(name: impl Into<String>, values: &[f64]) -> Answer {
        Answer::Ok {
            name: name.into(),
            data: values.iter().map(|v| format_float(*v)).collect(),
        }
    }

    /// `NAME:OK,True` / `NAME:OK,False`.
    pub fn ok_bool(name: impl Into<String>, value: bool) -> Answer {
        Answer::Ok {
            name: name.into(),
            data: vec![if value { "True" } else { "False" }.to_owned()],
        }
    }

    /// `NAME:OK,GRIPPER_1`.
    pub fn ok_tool(name: impl Into<String>, tool: Tool) -> Answer {
        Answer::Ok {
            name: name.into(),
            data: vec![tool.wire_name().to_owned()],
        }
    }

    /// `GET_HARDWARE_STATUS:OK,...` in the robot's layout (see [`HardwareStatus`]).
    pub fn ok_hardware_status(status: &HardwareStatus) -> Answer {
        Answer::Ok {
            name: "GET_HARDWARE_STATUS".to_owned(),
            data: status.to_fields(),
        }
    }

    /// `NAME:KO,"reason"`, the usual refusal.
    pub fn ko(name: impl Into<String>, reason: impl Into<String>) -> Answer {
        Answer::Ko {
            name: name.into(),
            reason: reason.into(),
            quoted: true,
            space_after_colon: false,
        }
    }

    /// `NAME:KO,reason` without quotes.
    pub fn ko_unquoted(name: impl Into<String>, reason: impl Into<String>) -> Answer {
        Answer::Ko {
            name: name.into(),
            reason: reason.into(),
            quoted: false,
            space_after_colon: false,
        }
    }

    /// What the robot answers a request that arrives while it executes another:
    /// `NAME:KO,Robot is busy right now, command ignored.` (NAME: the text before the first
    /// `:`, or the whole text).
    pub fn busy(request_text: &str) -> Answer {
        let name = request_text.split_once(':').map_or(request_text, |(n, _)| n);
        Answer::ko_unquoted(name, "Robot is busy right now, command ignored.")
    }

    /// The answer's command name.
    pub fn name(&self) -> &str {
        match self {
            Answer::Ok { name, .. } | Answer::Long { name, .. } | Answer::Ko { name, .. } => name,
        }
    }

    /// True for OK answers (short or long).
    pub fn is_ok(&self) -> bool {
        !matches!(self, Answer::Ko { .. })
    }

    /// The exact text to send.
    pub fn to_wire(&self) -> String {
        match self {
            Answer::Ok { name, data } if data.is_empty() => format!("{name}:OK"),
            Answer::Ok { name, data } => format!("{name}:OK,{}", data.join(",")),
            Answer::Long { name, payload } => format!("{name}:OK,{},{payload}", payload.len()),
            Answer::Ko {
                name,
                reason,
                quoted,
                space_after_colon,
            } => {
                let colon = if *space_after_colon { ": " } else { ":" };
                if *quoted {
                    format!("{name}{colon}KO,\"{reason}\"")
                } else {
                    format!("{name}{colon}KO,{reason}")
                }
            }
        }
    }

    /// The data of an OK answer, or the KO as an error.
    pub fn data(&self) -> Result<&[String], AnswerError> {
        match self {
            Answer::Ok { data, .. } => Ok(data),
            Answer::Long { .. } => Err(AnswerError::Shape {
                expected: "a short OK answer",
            }),
            Answer::Ko { name, reason, .. } => Err(AnswerError::Ko {
                name: name.clone(),
                reason: reason.clone(),
            }),
        }
    }

    /// The floats of `GET_JOINTS` / `GET_POSE` answers.
    pub fn floats<const N: usize>(&self) -> Result<[f64; N], AnswerError> {
        let data = self.data()?;
        if data.len() != N {
            return Err(AnswerError::Shape {
                expected: "a fixed number of floats",
            });
        }
        let mut out = [0.0; N];
        for (i, (v, text)) in out.iter_mut().zip(data).enumerate() {
            *v = super::parse_python_float(text)
                .filter(|f| f.is_finite())
                .ok_or_else(|| AnswerError::Field {
                    index: i,
                    text: text.clone(),
                })?;
        }
        Ok(out)
    }

    /// The boolean of `GET_LEARNING_MODE`.
    pub fn bool_value(&self) -> Result<bool, AnswerError> {
        match self.data()? {
            [v] if v == "True" => Ok(true),
            [v] if v == "False" => Ok(false),
            [v] => Err(AnswerError::Field {
                index: 0,
                text: v.clone(),
            }),
            _ => Err(AnswerError::Shape {
                expected: "one boolean",
            }),
        }
    }

    /// The tool of `GET_CURRENT_TOOL_ID`.
    pub fn tool(&self) -> Result<Tool, AnswerError> {
        match self.data()? {
            [v] => Tool::from_wire_name(v).ok_or_else(|| AnswerError::Field {
                index: 0,
                text: v.clone(),
            }),
            _ => Err(AnswerError::Shape {
                expected: "one tool name",
            }),
        }
    }

    /// The status of `GET_HARDWARE_STATUS`.
    pub fn hardware_status(&self) -> Result<HardwareStatus, AnswerError> {
        HardwareStatus::from_fields(self.data()?)
    }
}

/// Why an answer does not carry what was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnswerError {
    #[error("the robot refused {name}: {reason}")]
    Ko { name: String, reason: String },
    #[error("the answer is not {expected}")]
    Shape { expected: &'static str },
    #[error("answer field {index} ({text:?}) is not valid")]
    Field { index: usize, text: String },
}

/// How a complete OK answer to the request in flight looks (the client knows what it asked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnswerShape {
    /// `NAME:OK` (moves, settings, tool actions).
    Empty,
    /// `NAME:OK,f1,...,fn`: n floats (GET_JOINTS, GET_POSE: 6). The last float has no
    /// visible end: complete once the line is quiet.
    Floats(usize),
    /// `NAME:OK,True|False` (GET_LEARNING_MODE): complete when the word is.
    Bool,
    /// `NAME:OK,GRIPPER_1` (GET_CURRENT_TOOL_ID): complete when the name is (no tool name is a
    /// prefix of another).
    ToolName,
    /// `GET_HARDWARE_STATUS:OK,...`: 11 top-level fields (see [`HardwareStatus`]), complete
    /// when the last one's closing bracket arrives.
    HardwareStatus,
    /// `NAME:OK,<len>,<payload>`: complete when `len` payload bytes have arrived.
    Long,
}

/// What the bytes fed so far amount to.
#[derive(Debug, Clone, PartialEq)]
pub enum Feed {
    /// More bytes are needed: keep reading with the request's normal timeout.
    Incomplete,
    /// This is a whole answer unless more bytes follow: read again with a short quiet timeout
    /// and, if nothing comes, call [`AnswerParser::finish_on_quiet`] (which returns it). KO
    /// answers and answers ending in a number are like this.
    CompleteIfQuiet(Answer),
    /// A whole answer whose end is certain.
    Complete(Answer),
    /// The bytes cannot be the awaited answer (the raw text, lossily decoded). Sticky.
    Error(String),
}

/// Reassembles one answer from bytes as they arrive. One parser per request.
#[derive(Debug, Clone)]
pub struct AnswerParser {
    expected_name: String,
    shape: AnswerShape,
    /// The request as sent, when known: then only `<that text>:KO,...` is accepted as the
    /// robot's "Incorrect command format." echo.
    request_text: Option<String>,
    buffer: Vec<u8>,
    state: ParserState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ParserState {
    Open,
    Done,
    Failed,
}

/// The classification of a buffer.
enum Eval {
    Incomplete,
    Provisional(Answer),
    Complete(Answer),
    Invalid,
}

impl AnswerParser {
    /// A parser for the answer to a command named `expected_name` with a successful answer of
    /// `shape`. Any text starting with `expected_name:` and holding `:KO,` is accepted as a
    /// format-error echo.
    pub fn new(expected_name: impl Into<String>, shape: AnswerShape) -> AnswerParser {
        AnswerParser {
            expected_name: expected_name.into(),
            shape,
            request_text: None,
            buffer: Vec::new(),
            state: ParserState::Open,
        }
    }

    /// A parser for the answer to `request`.
    pub fn for_request(request: &super::Request) -> AnswerParser {
        AnswerParser {
            request_text: Some(request.to_wire()),
            ..AnswerParser::new(request.name(), request.answer_shape())
        }
    }

    /// The bytes received so far.
    pub fn buffered(&self) -> &[u8] {
        &self.buffer
    }

    fn raw_text(&self) -> String {
        String::from_utf8_lossy(&self.buffer).into_owned()
    }

    /// Adds bytes as they arrive and says what the answer amounts to.
    pub fn feed(&mut self, bytes: &[u8]) -> Feed {
        match self.state {
            ParserState::Failed => {
                let room = MAX_ANSWER_BYTES.saturating_sub(self.buffer.len());
                self.buffer
                    .extend_from_slice(bytes.get(..room.min(bytes.len())).unwrap_or_default());
                return Feed::Error(self.raw_text());
            }
            ParserState::Done if bytes.is_empty() => return Feed::Incomplete,
            ParserState::Done => {
                // Bytes after a certain end: not one answer.
                self.buffer.extend_from_slice(bytes);
                self.state = ParserState::Failed;
                return Feed::Error(self.raw_text());
            }
            ParserState::Open => {}
        }
        self.buffer.extend_from_slice(bytes);
        match self.evaluate() {
            Eval::Incomplete => Feed::Incomplete,
            Eval::Provisional(answer) => Feed::CompleteIfQuiet(answer),
            Eval::Complete(answer) => {
                self.state = ParserState::Done;
                Feed::Complete(answer)
            }
            Eval::Invalid => {
                self.state = ParserState::Failed;
                Feed::Error(self.raw_text())
            }
        }
    }

    /// Called by the I/O layer when no byte arrived for a short quiet time: the answer as it
    /// stands if it is a whole one (a KO with its whole reason, floats with their last digit),
    /// else `None` (keep waiting or time out).
    pub fn finish_on_quiet(&mut self) -> Option<Answer> {
        if self.state != ParserState::Open {
            return None;
        }
        match self.evaluate() {
            Eval::Provisional(answer) | Eval::Complete(answer) => {
                self.state = ParserState::Done;
                Some(answer)
            }
            Eval::Incomplete | Eval::Invalid => None,
        }
    }

    fn evaluate(&self) -> Eval {
        let buf = self.buffer.as_slice();
        let name = self.expected_name.as_bytes();
        if buf.len() < name.len() {
            return if name.starts_with(buf) {
                Eval::Incomplete
            } else {
                Eval::Invalid
            };
        }
        let Some(rest) = buf.strip_prefix(name) else {
            return Eval::Invalid;
        };
        let Some((&first, rest)) = rest.split_first() else {
            return Eval::Incomplete;
        };
        if first != b':' {
            return Eval::Invalid;
        }
        let name = self.expected_name.clone();
        let eval = if let Some(body) = rest.strip_prefix(b"OK") {
            self.ok_body(name, body)
        } else if let Some(reason) = rest.strip_prefix(b"KO,") {
            ko(name, reason, false)
        } else if let Some(reason) = rest.strip_prefix(b" KO,") {
            ko(name, reason, true)
        } else if [&b"OK"[..], b"KO,", b" KO,"].iter().any(|m| m.starts_with(rest)) {
            Eval::Incomplete
        } else {
            // Not an OK/KO of this name: perhaps the robot's whole-text format-error echo.
            self.format_echo(buf)
        };
        match eval {
            Eval::Incomplete if buf.len() > MAX_ANSWER_BYTES && self.shape != AnswerShape::Long => {
                Eval::Invalid
            }
            other => other,
        }
    }

    /// `<whole request text>:KO,Incorrect command format.` (and any reason after `:KO,`).
    fn format_echo(&self, buf: &[u8]) -> Eval {
        const MARKER: &[u8] = b":KO,";
        match &self.request_text {
            Some(text) => {
                let text = text.as_bytes();
                if buf.len() < text.len() + MARKER.len() {
                    let expected: Vec<u8> = [text, MARKER].concat();
                    return if expected.starts_with(buf) {
                        Eval::Incomplete
                    } else {
                        Eval::Invalid
                    };
                }
                match buf.strip_prefix(text).and_then(|r| r.strip_prefix(MARKER)) {
                    Some(reason) => ko(String::from_utf8_lossy(text).into_owned(), reason, false),
                    None => Eval::Invalid,
                }
            }
            None => match buf.windows(MARKER.len()).position(|w| w == MARKER) {
                Some(at) => {
                    let name = String::from_utf8_lossy(buf.get(..at).unwrap_or_default()).into_owned();
                    ko(name, buf.get(at + MARKER.len()..).unwrap_or_default(), false)
                }
                None if buf.len() > MAX_ANSWER_BYTES => Eval::Invalid,
                None => Eval::Incomplete,
            },
        }
    }

    /// What follows `NAME:OK`.
    fn ok_body(&self, name: String, body: &[u8]) -> Eval {
        if matches!(self.shape, AnswerShape::Empty | AnswerShape::Floats(0)) {
            return if body.is_empty() {
                Eval::Complete(Answer::ok(name))
            } else {
                Eval::Invalid
            };
        }
        let Some((&first, data)) = body.split_first() else {
            return Eval::Incomplete;
        };
        if first != b',' {
            return Eval::Invalid;
        }
        if self.shape == AnswerShape::Long {
            return long_body(name, data);
        }
        let Ok(data) = std::str::from_utf8(data) else {
            return Eval::Invalid;
        };
        let ok = |fields: Vec<String>| Answer::Ok {
            name: name.clone(),
            data: fields,
        };
        match self.shape {
            AnswerShape::Floats(n) => {
                let fields: Vec<&str> = data.split(',').collect();
                if fields.len() > n {
                    return Eval::Invalid;
                }
                let (last, complete) = match fields.split_last() {
                    Some(split) => split,
                    None => return Eval::Incomplete,
                };
                if complete.iter().any(|f| !is_finite_float(f)) {
                    return Eval::Invalid;
                }
                if fields.len() == n && is_finite_float(last) {
                    Eval::Provisional(ok(fields.iter().map(|f| (*f).to_owned()).collect()))
                } else if is_float_prefix(last) {
                    Eval::Incomplete
                } else {
                    Eval::Invalid
                }
            }
            AnswerShape::Bool => word(data, &["True", "False"], ok),
            AnswerShape::ToolName => {
                let names: Vec<&str> = Tool::ALL.iter().map(|t| t.wire_name()).collect();
                word(data, &names, ok)
            }
            AnswerShape::HardwareStatus => match split_top_level(data, false) {
                None => Eval::Invalid,
                Some(split) if split.fields.len() > HardwareStatus::FIELD_COUNT => Eval::Invalid,
                Some(split) if split.fields.len() == HardwareStatus::FIELD_COUNT && split.balanced => {
                    let last_closed = split
                        .fields
                        .last()
                        .is_some_and(|f| f.ends_with(')') || f.ends_with(']'));
                    let fields = split.fields.iter().map(|f| (*f).to_owned()).collect();
                    if last_closed {
                        Eval::Complete(ok(fields))
                    } else if split.fields.last().is_some_and(|f| !f.is_empty()) {
                        Eval::Provisional(ok(fields))
                    } else {
                        Eval::Incomplete
                    }
                }
                Some(_) => Eval::Incomplete,
            },
            AnswerShape::Empty | AnswerShape::Long => Eval::Invalid,
        }
    }
}

/// One word out of `words`: complete when equal, incomplete while a prefix.
fn word(data: &str, words: &[&str], ok: impl Fn(Vec<String>) -> Answer) -> Eval {
    if words.contains(&data) {
        Eval::Complete(ok(vec![data.to_owned()]))
    } else if words.iter().any(|w| w.starts_with(data)) {
        Eval::Incomplete
    } else {
        Eval::Invalid
    }
}

/// `<len>,<payload>` of a long answer.
fn long_body(name: String, data: &[u8]) -> Eval {
    let digits = data.iter().take_while(|b| b.is_ascii_digit()).count();
    if digits > 9 {
        return Eval::Invalid;
    }
    let Some(&next) = data.get(digits) else {
        return Eval::Incomplete;
    };
    if next != b',' || digits == 0 {
        return Eval::Invalid;
    }
    let length: usize = data
        .get(..digits)
        .unwrap_or_default()
        .iter()
        .fold(0, |acc, b| acc * 10 + usize::from(b - b'0'));
    if length > MAX_LONG_PAYLOAD_BYTES {
        return Eval::Invalid;
    }
    let payload = data.get(digits + 1..).unwrap_or_default();
    match payload.len().cmp(&length) {
        std::cmp::Ordering::Less => Eval::Incomplete,
        std::cmp::Ordering::Greater => Eval::Invalid,
        std::cmp::Ordering::Equal => match std::str::from_utf8(payload) {
            Ok(text) => Eval::Complete(Answer::Long {
                name,
                payload: text.to_owned(),
            }),
            Err(_) => Eval::Invalid,
        },
    }
}

/// A KO whose reason is `reason` so far: whole if nothing more comes.
fn ko(name: String, reason: &[u8], space_after_colon: bool) -> Eval {
    let text = String::from_utf8_lossy(reason);
    let quoted = text.len() >= 2 && text.starts_with('"') && text.ends_with('"');
    let reason = if quoted {
        text.get(1..text.len() - 1).unwrap_or_default().to_owned()
    } else {
        text.into_owned()
    };
    Eval::Provisional(Answer::Ko {
        name,
        reason,
        quoted,
        space_after_colon,
    })
}

fn is_finite_float(text: &str) -> bool {
    !text.is_empty()
        && text.bytes().all(|b| b"0123456789+-.eE".contains(&b))
        && text.parse::<f64>().is_ok_and(f64::is_finite)
}

/// Could `text` still grow into a float (Python's `str(float)`: digits, sign, dot, exponent)?
fn is_float_prefix(text: &str) -> bool {
    text.bytes().all(|b| b"0123456789+-.eE".contains(&b))
}

#[cfg(test)]
mod tests {
    use super::super::Request;
    use super::*;
    use proptest::prelude::*;

    /// Feeds `text` byte by byte; returns every intermediate verdict and the final answer
    /// (after a quiet gap if needed).
    fn feed_bytewise(parser: &mut AnswerParser, text: &[u8]) -> (Vec<Feed>, Option<Answer>) {
        let mut verdicts = Vec::new();
        for b in text {
            verdicts.push(parser.feed(std::slice::from_ref(b)));
        }
        let last = verdicts.last().cloned();
        let answer = match last {
            Some(Feed::Complete(a)) => Some(a),
            Some(Feed::CompleteIfQuiet(_)) => parser.finish_on_quiet(),
            _ => None,
        };
        (verdicts, answer)
    }

    fn parse_whole(request: &Request, text: &str) -> Option<Answer> {
        let mut parser = AnswerParser::for_request(request);
        let (verdicts, answer) = feed_bytewise(&mut parser, text.as_bytes());
        assert!(
            !verdicts.iter().any(|v| matches!(v, Feed::Error(_))),
            "{text:?}: {verdicts:?}"
        );
        answer
    }

    #[test]
    fn documented_answers_parse_byte_by_byte() {
        let a = parse_whole(&Request::OpenGripper(Tool::Gripper3, 200), "OPEN_GRIPPER:OK").unwrap();
        assert_eq!(a, Answer::ok("OPEN_GRIPPER"));
        let a = parse_whole(
            &Request::GetJoints,
            "GET_JOINTS:OK,0.0,0.640187,-1.397485,0.0,0.0,0.0",
        )
        .unwrap();
        assert_eq!(
            a.floats::<6>().unwrap(),
            [0.0, 0.640187, -1.397485, 0.0, 0.0, 0.0]
        );
        let a = parse_whole(&Request::GetCurrentToolId, "GET_CURRENT_TOOL_ID:OK,GRIPPER_1").unwrap();
        assert_eq!(a.tool().unwrap(), Tool::Gripper1);
        let a = parse_whole(&Request::GetLearningMode, "GET_LEARNING_MODE:OK,False").unwrap();
        assert!(!a.bool_value().unwrap());
        let a = parse_whole(
            &Request::SetLearningMode(true),
            "SET_LEARNING_MODE:KO,\"Incorrect number of parameter(s) given.\"",
        )
        .unwrap();
        assert_eq!(
            a,
            Answer::ko("SET_LEARNING_MODE", "Incorrect number of parameter(s) given.")
        );
        assert_eq!(
            a.data(),
            Err(AnswerError::Ko {
                name: "SET_LEARNING_MODE".into(),
                reason: "Incorrect number of parameter(s) given.".into()
            })
        );
    }

    #[test]
    fn certain_ends_complete_at_the_last_byte_and_uncertain_ones_wait_for_quiet() {
        let mut p = AnswerParser::for_request(&Request::MoveJoints([0.0; 6]));
        assert_eq!(p.feed(b"MOVE_JOINTS:O"), Feed::Incomplete);
        assert_eq!(p.feed(b"K"), Feed::Complete(Answer::ok("MOVE_JOINTS")));
        // Nothing may follow a certain end.
        assert!(matches!(p.feed(b"x"), Feed::Error(_)));

        let mut p = AnswerParser::for_request(&Request::GetPose);
        assert_eq!(p.feed(b"GET_POSE:OK,0.1,0.2,0.3,0.0,1.5"), Feed::Incomplete);
        assert!(matches!(p.feed(b",0.2"), Feed::CompleteIfQuiet(_)));
        // The last number was still arriving.
        let Feed::CompleteIfQuiet(a) = p.feed(b"5") else {
            panic!()
        };
        assert_eq!(a.floats::<6>().unwrap()[5], 0.25);
        assert_eq!(p.finish_on_quiet().unwrap().floats::<6>().unwrap()[5], 0.25);
        assert_eq!(p.finish_on_quiet(), None);

        let mut p = AnswerParser::for_request(&Request::GetLearningMode);
        assert_eq!(p.feed(b"GET_LEARNING_MODE:OK,Tr"), Feed::Incomplete);
        assert_eq!(p.finish_on_quiet(), None);
        assert!(matches!(p.feed(b"ue"), Feed::Complete(_)));
    }

    #[test]
    fn every_error_shape_is_parsed_with_its_whole_reason() {
        // Quoted, from API and parameter checks.
        let req = Request::SetArmMaxVelocity(0);
        let a = parse_whole(
            &req,
            "SET_ARM_MAX_VELOCITY:KO,\"Value must be between 1 and 100\"",
        )
        .unwrap();
        assert_eq!(
            a,
            Answer::ko("SET_ARM_MAX_VELOCITY", "Value must be between 1 and 100")
        );
        // Space after the colon.
        let a = parse_whole(&Request::GetJoints, "GET_JOINTS: KO,\"Unknown command\"").unwrap();
        assert_eq!(
            a,
            Answer::Ko {
                name: "GET_JOINTS".into(),
                reason: "Unknown command".into(),
                quoted: true,
                space_after_colon: true
            }
        );
        // Unquoted, with commas, quotes and newlines in the reason.
        let reason = "An error occured while executing the last command. Error: \"x\", y,\nz";
        let text = format!("MOVE_POSE:KO,{reason}");
        let a = parse_whole(&Request::MovePose([0.2, 0.0, 0.3, 0.0, 0.0, 0.0]), &text).unwrap();
        assert_eq!(a, Answer::ko_unquoted("MOVE_POSE", reason));
        assert_eq!(a.to_wire(), text);
        let a = parse_whole(
            &Request::GetPose,
            "GET_POSE:KO,Robot is busy right now, command ignored.",
        )
        .unwrap();
        assert_eq!(a, Answer::busy("GET_POSE"));
        // A quoted reason holding quotes and a newline.
        let text = "CALIBRATE:KO,\"Expected one of the following: [MANUAL, AUTO].\nGiven: \"x\"\"";
        let a = parse_whole(&Request::Calibrate(super::super::CalibrateMode::Auto), text).unwrap();
        assert_eq!(a.to_wire(), text);
    }

    #[test]
    fn the_whole_text_format_error_echo_is_recognised() {
        // With the name only, any text after "NAME:" up to ":KO," is the echoed request.
        let mut p = AnswerParser::new("MOVE_JOINTS", AnswerShape::Empty);
        let text = b"MOVE_JOINTS:1:2:KO,Incorrect command format.";
        let (verdicts, answer) = feed_bytewise(&mut p, text);
        assert!(
            !verdicts.iter().any(|v| matches!(v, Feed::Error(_))),
            "{verdicts:?}"
        );
        assert_eq!(
            answer,
            Some(Answer::ko_unquoted(
                "MOVE_JOINTS:1:2",
                "Incorrect command format."
            ))
        );
        // With the request known, only its own echo is accepted.
        let req = Request::GetJoints;
        let mut p = AnswerParser::for_request(&req);
        assert!(matches!(
            p.feed(b"GET_JOINTS:1:2:KO,Incorrect command format."),
            Feed::Error(_)
        ));
        let mut p = AnswerParser::for_request(&req);
        assert!(matches!(
            p.feed(b"GET_JOINTS:KO,Incorrect command format."),
            Feed::CompleteIfQuiet(_)
        ));
    }

    #[test]
    fn wrong_answers_are_errors_with_the_raw_text() {
        let mut p = AnswerParser::for_request(&Request::GetJoints);
        assert_eq!(p.feed(b"GET_POSE:OK,1"), Feed::Error("GET_POSE:OK,1".into()));
        assert_eq!(p.feed(b"more"), Feed::Error("GET_POSE:OK,1more".into()));
        let mut p = AnswerParser::for_request(&Request::GetJoints);
        assert!(matches!(p.feed(b"GET_JOINTS:OK,1,2,3,4,5,6,7"), Feed::Error(_)));
        let mut p = AnswerParser::for_request(&Request::GetJoints);
        assert!(matches!(p.feed(b"GET_JOINTS:OK,1,abc"), Feed::Error(_)));
        let mut p = AnswerParser::for_request(&Request::GetJoints);
        assert!(matches!(p.feed(b"GET_JOINTS:OK,nan,0,0,0,0,0"), Feed::Error(_)));
        let mut p = AnswerParser::for_request(&Request::MoveJoints([0.0; 6]));
        assert!(matches!(p.feed(b"MOVE_JOINTS:OK,1"), Feed::Error(_)));
        let mut p = AnswerParser::for_request(&Request::GetCurrentToolId);
        assert!(matches!(p.feed(b"GET_CURRENT_TOOL_ID:OK,HAMMER"), Feed::Error(_)));
        // Two answers in one read are not one answer.
        let mut p = AnswerParser::for_request(&Request::MoveJoints([0.0; 6]));
        assert!(matches!(p.feed(b"MOVE_JOINTS:OKMOVE_JOINTS:OK"), Feed::Error(_)));
    }

    #[test]
    fn exponent_floats_from_python_are_accepted() {
        // Python 2's str(1e-05) is "1e-05".
        let a = parse_whole(
            &Request::GetJoints,
            "GET_JOINTS:OK,1e-05,0.0,0.0,-2.5e-06,0.0,0.0",
        )
        .unwrap();
        assert_eq!(a.floats::<6>().unwrap()[0], 1e-5);
    }

    #[test]
    fn long_answers_use_the_byte_count() {
        let answer = Answer::Long {
            name: "GET_WORKSPACE_LIST".into(),
            payload: "ws_1,ws_2:a,b".into(),
        };
        let wire = answer.to_wire();
        assert_eq!(wire, "GET_WORKSPACE_LIST:OK,13,ws_1,ws_2:a,b");
        let mut p = AnswerParser::new("GET_WORKSPACE_LIST", AnswerShape::Long);
        let (verdicts, got) = feed_bytewise(&mut p, wire.as_bytes());
        assert!(
            verdicts[..verdicts.len() - 1]
                .iter()
                .all(|v| *v == Feed::Incomplete)
        );
        assert_eq!(got, Some(answer));
        let mut p = AnswerParser::new("GET_WORKSPACE_LIST", AnswerShape::Long);
        assert!(matches!(p.feed(b"GET_WORKSPACE_LIST:OK,2,abc"), Feed::Error(_)));
        let mut p = AnswerParser::new("GET_WORKSPACE_LIST", AnswerShape::Long);
        assert!(matches!(
            p.feed(b"GET_WORKSPACE_LIST:OK,99999999999,"),
            Feed::Error(_)
        ));
    }

    #[test]
    fn hardware_status_completes_at_its_closing_bracket() {
        let status = HardwareStatus::nominal();
        let answer = Answer::ok_hardware_status(&status);
        let wire = answer.to_wire();
        let mut p = AnswerParser::for_request(&Request::GetHardwareStatus);
        let (verdicts, got) = feed_bytewise(&mut p, wire.as_bytes());
        assert!(
            verdicts[..verdicts.len() - 1]
                .iter()
                .all(|v| *v == Feed::Incomplete),
            "{verdicts:?}"
        );
        assert!(matches!(verdicts.last(), Some(Feed::Complete(_))));
        assert_eq!(got.unwrap().hardware_status().unwrap(), status);
    }

    #[test]
    fn server_answers_round_trip_through_the_client_parser() {
        let cases = [
            (
                Request::GetJoints,
                Answer::ok_floats("GET_JOINTS", &[0.1, -0.2, 0.0, 3.0, -1e-7, 2.5]),
            ),
            (
                Request::GetPose,
                Answer::ok_floats("GET_POSE", &[0.2452, 0.0, 0.4175, 0.0, 0.0, 0.0]),
            ),
            (
                Request::GetLearningMode,
                Answer::ok_bool("GET_LEARNING_MODE", true),
            ),
            (
                Request::GetCurrentToolId,
                Answer::ok_tool("GET_CURRENT_TOOL_ID", Tool::None),
            ),
            (
                Request::Calibrate(super::super::CalibrateMode::Auto),
                Answer::ok("CALIBRATE"),
            ),
            (Request::GetJoints, Answer::busy("GET_JOINTS")),
        ];
        for (request, answer) in cases {
            assert_eq!(
                parse_whole(&request, &answer.to_wire()),
                Some(answer.clone()),
                "{answer:?}"
            );
        }
    }

    #[test]
    fn request_errors_parse_back_on_the_client() {
        for text in ["MOVE_JOINTS:1,2", "MOVE_JOINTS:0,-1.95,0,0,0,0", "MOVE_JOINTS"] {
            let err = super::super::parse_request(text).unwrap_err();
            let mut p = AnswerParser::new("MOVE_JOINTS", AnswerShape::Empty);
            p.feed(err.answer_text().as_bytes());
            assert_eq!(p.finish_on_quiet(), Some(err.answer()), "{text}");
        }
    }

    fn shapes() -> impl Strategy<Value = AnswerShape> {
        prop_oneof![
            Just(AnswerShape::Empty),
            (0usize..8).prop_map(AnswerShape::Floats),
            Just(AnswerShape::Bool),
            Just(AnswerShape::ToolName),
            Just(AnswerShape::HardwareStatus),
            Just(AnswerShape::Long),
        ]
    }

    proptest! {
        #[test]
        fn random_bytes_never_panic(
            shape in shapes(),
            prefix in proptest::option::of(prop_oneof![Just("GET_JOINTS:OK,".to_owned()), Just("GET_JOINTS:KO,".to_owned()), Just("GET_JOINTS:OK,3,".to_owned()), Just("GET_JOINTS:".to_owned())]),
            bytes in proptest::collection::vec(any::<u8>(), 0..200),
            cuts in proptest::collection::vec(1usize..20, 0..20),
        ) {
            let mut data = prefix.map(String::into_bytes).unwrap_or_default();
            data.extend(bytes);
            let mut p = AnswerParser::new("GET_JOINTS", shape);
            let mut rest = data.as_slice();
            for cut in cuts {
                let (chunk, tail) = rest.split_at(cut.min(rest.len()));
                let _ = p.feed(chunk);
                rest = tail;
            }
            let _ = p.feed(rest);
            let _ = p.finish_on_quiet();
        }

        #[test]
        fn ko_reasons_round_trip(reason in "[ -~\\n]{0,60}", quoted in any::<bool>()) {
            let answer = if quoted { Answer::ko("GET_POSE", reason.clone()) } else { Answer::ko_unquoted("GET_POSE", reason.clone()) };
            let mut p = AnswerParser::for_request(&Request::GetPose);
            let (_, got) = feed_bytewise(&mut p, answer.to_wire().as_bytes());
            let got = got.unwrap();
            // An unquoted reason that itself starts and ends with '"' reads back as quoted.
            prop_assert_eq!(got.to_wire(), answer.to_wire());
        }
    }
}
