//! The ASCII protocol of the Niryo One 2.x TCP server (port 40001), both sides, no I/O.
//!
//! The edge controller's driver builds [`Request`]s and parses the robot's answers with
//! [`AnswerParser`]; the twin parses requests with [`parse_request`] and writes [`Answer`]s.
//! One grammar for both keeps the twin byte-compatible with the robot, error quirks included
//! (`niryo-one.md` §1; the reasons are those of `niryo_one_tcp_server` 2.x, quoted where it
//! quotes them).
//!
//! Framing: requests and answers have **no terminator and no length prefix**. The robot reads a
//! request with one `recv(512)`, so a client keeps exactly one request in flight; the client
//! knows which answer it waits for and the [`AnswerParser`] uses that (name and shape) to tell
//! when an answer is complete. Answers whose end cannot be seen (a KO reason, a trailing
//! number) are complete once the line has been quiet for a short while: the I/O layer then calls
//! [`AnswerParser::finish_on_quiet`].

mod answer;
mod hardware_status;
mod request;

pub use answer::{
    Answer, AnswerError, AnswerParser, AnswerShape, Feed, MAX_ANSWER_BYTES, MAX_LONG_PAYLOAD_BYTES,
};
pub use hardware_status::HardwareStatus;
pub use request::{
    CalibrateMode, KNOWN_COMMANDS, MAX_GRIPPER_SPEED, MAX_POSE_XY_M, MAX_POSE_Z_M, MIN_GRIPPER_SPEED,
    MIN_POSE_Z_M, ROBOT_VALIDATOR_JOINT_LIMITS_RAD, Request, RequestError, ShiftAxis, parse_request,
    parse_request_syntax,
};

/// The TCP port of the robot's server.
pub const PORT: u16 = 40001;

/// A float as the robot writes and reads it: plain decimal, never exponent notation, with a
/// `.0` on integral values as Python's `str(float)` has (`0.0`, `-1.0`, `0.640187`). Non-finite
/// values come out as `NaN` / `inf` / `-inf` (the robot's `float()` reads them; validation
/// rejects them).
pub fn format_float(value: f64) -> String {
    // Rust's Display for f64 is the shortest round-trip decimal and never uses an exponent.
    let text = format!("{value}");
    if value.is_finite() && !text.contains('.') {
        format!("{text}.0")
    } else {
        text
    }
}

/// Python's `str.strip()` of ASCII whitespace, which `int()` and `float()` apply.
fn trim_python_whitespace(text: &str) -> &str {
    text.trim_matches(|c: char| matches!(c, ' ' | '\t' | '\n' | '\r' | '\x0b' | '\x0c'))
}

/// Python's `str.rstrip('\r\n')`, which the server applies to names and enum parameters.
fn rstrip_crlf(text: &str) -> &str {
    text.trim_end_matches(['\r', '\n'])
}

/// What Python's `float(text)` accepts (Rust's grammar is nearly the same: sign, digits, one
/// dot, exponent, `inf`/`nan`), or `None`.
fn parse_python_float(text: &str) -> Option<f64> {
    let t = trim_python_whitespace(text);
    if t.is_empty() || t.contains('_') {
        return None;
    }
    t.parse::<f64>().ok()
}

/// What Python's `int(text)` accepts: optional sign and decimal digits, surrounding whitespace
/// allowed. Values beyond i64 saturate (Python would keep them exact; they are out of every
/// range the robot checks either way).
fn parse_python_int(text: &str) -> Option<i64> {
    let t = trim_python_whitespace(text);
    let (negative, digits) = match t.as_bytes().first() {
        Some(b'-') => (true, t.get(1..)?),
        Some(b'+') => (false, t.get(1..)?),
        _ => (false, t),
    };
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let magnitude = digits.bytes().fold(0i64, |acc, b| {
        acc.saturating_mul(10).saturating_add(i64::from(b - b'0'))
    });
    Some(if negative { -magnitude } else { magnitude })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn floats_are_plain_decimal_with_python_zeros() {
        assert_eq!(format_float(0.0), "0.0");
        assert_eq!(format_float(-0.0), "-0.0");
        assert_eq!(format_float(1.0), "1.0");
        assert_eq!(format_float(0.640187), "0.640187");
        assert_eq!(format_float(-1.397485), "-1.397485");
        assert_eq!(format_float(1e-7), "0.0000001");
        assert_eq!(format_float(1e21), "1000000000000000000000.0");
        assert_eq!(format_float(f64::NAN), "NaN");
        assert_eq!(format_float(f64::INFINITY), "inf");
    }

    #[test]
    fn python_number_parsing() {
        assert_eq!(parse_python_float(" 1.5\n"), Some(1.5));
        assert_eq!(parse_python_float("1e-05"), Some(1e-5));
        assert_eq!(parse_python_float(".5"), Some(0.5));
        assert_eq!(parse_python_float("abc"), None);
        assert_eq!(parse_python_float(""), None);
        assert_eq!(parse_python_float("1_0"), None);
        assert_eq!(parse_python_int(" 50\n"), Some(50));
        assert_eq!(parse_python_int("+7"), Some(7));
        assert_eq!(parse_python_int("-0005"), Some(-5));
        assert_eq!(parse_python_int("5.0"), None);
        assert_eq!(parse_python_int("-"), None);
        assert_eq!(parse_python_int("99999999999999999999999"), Some(i64::MAX));
        assert_eq!(rstrip_crlf("AUTO\r\n"), "AUTO");
    }

    proptest! {
        #[test]
        fn formatted_floats_never_use_exponents_and_round_trip(v in proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO) {
            let text = format_float(v);
            prop_assert!(!text.contains('e') && !text.contains('E'), "{}", text);
            prop_assert_eq!(parse_python_float(&text), Some(v));
        }
    }
}
