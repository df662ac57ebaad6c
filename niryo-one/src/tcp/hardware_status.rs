//! The GET_HARDWARE_STATUS answer: the robot joins 11 Python values with commas, some of them
//! Python list/tuple reprs that hold commas themselves.
//!
//! Layout (`niryo_one_tcp_server` 2.x, `__get_hardware_status`; sample from Niryo's C# client
//! tests):
//!
//! ```text
//! GET_HARDWARE_STATUS:OK,59,2,True,'',0,False,['Stepper Axis 1', ..., 'Servo Axis 6'],
//!   ['Niryo Stepper', ..., 'DXL XL-320'],(34, 34, 37, 43, 45, 37),(0.0, 0.0, 0.0, 11.3, 11.2, 7.9),
//!   (0, 0, 0, 0, 0, 0)
//! ```
//!
//! (one line on the wire): rpi_temperature (int, °C), hardware_version (int), connection_up
//! (True/False), error_message (in single quotes, unescaped), calibration_needed (int 0/1),
//! calibration_in_progress (True/False), motor_names and motor_types (Python lists of str),
//! temperatures (tuple of int, °C), voltages (tuple of float, V), hardware_errors (tuple of
//! int).

use super::answer::AnswerError;
use super::{format_float, parse_python_float, parse_python_int};

/// The robot's hardware status, as GET_HARDWARE_STATUS reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct HardwareStatus {
    pub rpi_temperature_c: i64,
    pub hardware_version: i64,
    pub connection_up: bool,
    pub error_message: String,
    /// 1 when the motors need a calibration (an int32 in the ROS message).
    pub calibration_needed: i64,
    pub calibration_in_progress: bool,
    pub motor_names: Vec<String>,
    pub motor_types: Vec<String>,
    pub temperatures_c: Vec<i64>,
    pub voltages_v: Vec<f64>,
    pub hardware_errors: Vec<i64>,
}

impl HardwareStatus {
    /// Number of top-level fields in the answer.
    pub const FIELD_COUNT: usize = 11;

    /// A healthy, calibrated hardware-V2 robot (the values of Niryo's own sample).
    pub fn nominal() -> HardwareStatus {
        HardwareStatus {
            rpi_temperature_c: 59,
            hardware_version: 2,
            connection_up: true,
            error_message: String::new(),
            calibration_needed: 0,
            calibration_in_progress: false,
            motor_names: [
                "Stepper Axis 1",
                "Stepper Axis 2",
                "Stepper Axis 3",
                "Servo Axis 4",
                "Servo Axis 5",
                "Servo Axis 6",
            ]
            .map(String::from)
            .to_vec(),
            motor_types: [
                "Niryo Stepper",
                "Niryo Stepper",
                "Niryo Stepper",
                "DXL XL-430",
                "DXL XL-430",
                "DXL XL-320",
            ]
            .map(String::from)
            .to_vec(),
            temperatures_c: vec![34, 34, 37, 43, 45, 37],
            voltages_v: vec![0.0, 0.0, 0.0, 11.3, 11.2, 7.9],
            hardware_errors: vec![0; 6],
        }
    }

    /// The 11 answer fields, written as the robot's Python writes them.
    pub fn to_fields(&self) -> Vec<String> {
        vec![
            self.rpi_temperature_c.to_string(),
            self.hardware_version.to_string(),
            python_bool(self.connection_up).to_owned(),
            format!("'{}'", self.error_message),
            self.calibration_needed.to_string(),
            python_bool(self.calibration_in_progress).to_owned(),
            python_list(self.motor_names.iter().map(|n| python_str_repr(n))),
            python_list(self.motor_types.iter().map(|n| python_str_repr(n))),
            python_tuple(self.temperatures_c.iter().map(i64::to_string)),
            python_tuple(self.voltages_v.iter().map(|v| format_float(*v))),
            python_tuple(self.hardware_errors.iter().map(i64::to_string)),
        ]
    }

    /// Reads the 11 answer fields.
    pub fn from_fields(fields: &[String]) -> Result<HardwareStatus, AnswerError> {
        let [
            rpi_temperature,
            hardware_version,
            connection_up,
            error_message,
            calibration_needed,
            calibration_in_progress,
            motor_names,
            motor_types,
            temperatures,
            voltages,
            hardware_errors,
        ] = fields
        else {
            return Err(AnswerError::Shape {
                expected: "the 11 fields of GET_HARDWARE_STATUS",
            });
        };
        let bad = |index: usize, text: &str| AnswerError::Field {
            index,
            text: text.to_owned(),
        };
        let int = |index: usize, text: &str| parse_python_int(text).ok_or_else(|| bad(index, text));
        let boolean = |index: usize, text: &str| match text {
            "True" => Ok(true),
            "False" => Ok(false),
            _ => Err(bad(index, text)),
        };
        let strings = |index: usize, text: &str| -> Result<Vec<String>, AnswerError> {
            sequence_items(text)
                .ok_or_else(|| bad(index, text))?
                .into_iter()
                .map(|item| python_str_value(item).ok_or_else(|| bad(index, text)))
                .collect()
        };
        let ints = |index: usize, text: &str| -> Result<Vec<i64>, AnswerError> {
            sequence_items(text)
                .ok_or_else(|| bad(index, text))?
                .into_iter()
                .map(|item| parse_python_int(item).ok_or_else(|| bad(index, text)))
                .collect()
        };
        let floats = |index: usize, text: &str| -> Result<Vec<f64>, AnswerError> {
            sequence_items(text)
                .ok_or_else(|| bad(index, text))?
                .into_iter()
                .map(|item| parse_python_float(item).ok_or_else(|| bad(index, text)))
                .collect()
        };
        Ok(HardwareStatus {
            rpi_temperature_c: int(0, rpi_temperature)?,
            hardware_version: int(1, hardware_version)?,
            connection_up: boolean(2, connection_up)?,
            error_message: python_str_value(error_message).ok_or_else(|| bad(3, error_message))?,
            calibration_needed: int(4, calibration_needed)?,
            calibration_in_progress: boolean(5, calibration_in_progress)?,
            motor_names: strings(6, motor_names)?,
            motor_types: strings(7, motor_types)?,
            temperatures_c: ints(8, temperatures)?,
            voltages_v: floats(9, voltages)?,
            hardware_errors: ints(10, hardware_errors)?,
        })
    }
}

fn python_bool(value: bool) -> &'static str {
    if value { "True" } else { "False" }
}

/// Python's `repr()` of a str: single quotes unless the text holds a `'` and no `"`.
fn python_str_repr(text: &str) -> String {
    let use_double = text.contains('\'') && !text.contains('"');
    let quote = if use_double { '"' } else { '\'' };
    let mut out = String::with_capacity(text.len() + 2);
    out.push(quote);
    for c in text.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c == quote => {
                out.push('\\');
                out.push(c);
            }
            c => out.push(c),
        }
    }
    out.push(quote);
    out
}

/// The value of a Python str repr (`'...'` or `"..."`), or of the error_message field (which
/// the robot puts in single quotes without escaping anything).
fn python_str_value(text: &str) -> Option<String> {
    let text = text.trim();
    let quote = text.chars().next().filter(|c| *c == '\'' || *c == '"')?;
    let inner = text.strip_prefix(quote)?.strip_suffix(quote)?;
    let mut out = String::with_capacity(inner.len());
    let mut chars = inner.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('r') => out.push('\r'),
                Some('t') => out.push('\t'),
                Some(other) => out.push(other),
                None => out.push('\\'),
            }
        } else {
            out.push(c);
        }
    }
    Some(out)
}

fn python_list(items: impl Iterator<Item = String>) -> String {
    format!("[{}]", items.collect::<Vec<_>>().join(", "))
}

/// Python's tuple repr: `()`, `(1,)`, `(1, 2)`.
fn python_tuple(items: impl Iterator<Item = String>) -> String {
    let items: Vec<String> = items.collect();
    match items.as_slice() {
        [one] => format!("({one},)"),
        _ => format!("({})", items.join(", ")),
    }
}

/// The items of a `[...]` or `(...)` repr, trimmed (a trailing comma allowed).
fn sequence_items(text: &str) -> Option<Vec<&str>> {
    let text = text.trim();
    let inner = text
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .or_else(|| text.strip_prefix('(').and_then(|t| t.strip_suffix(')')))?;
    let split = split_top_level(inner, true)?;
    if !split.balanced {
        return None;
    }
    let mut items: Vec<&str> = split.fields.into_iter().map(str::trim).collect();
    if items.last().is_some_and(|s| s.is_empty()) {
        items.pop();
    }
    if items.iter().any(|s| s.is_empty()) {
        return None;
    }
    Some(items)
}

/// Top-level comma-separated fields of Python reprs.
pub(crate) struct TopLevelSplit<'a> {
    pub(crate) fields: Vec<&'a str>,
    /// No bracket or quote is left open at the end.
    pub(crate) balanced: bool,
}

/// Splits at commas outside brackets and quotes. A quote closes only where a `,` `]` `)`
/// follows (so an apostrophe inside an unescaped message does not end it), or at the very end
/// of the text when the text is `complete` (while an answer is still arriving, more may come).
/// `None` when a bracket closes that was not open.
pub(crate) fn split_top_level(text: &str, complete: bool) -> Option<TopLevelSplit<'_>> {
    let bytes = text.as_bytes();
    let mut fields = Vec::new();
    let mut brackets: Vec<u8> = Vec::new();
    let mut quote: Option<u8> = None;
    let mut start = 0;
    let mut i = 0;
    while let Some(&b) = bytes.get(i) {
        match quote {
            Some(q) => {
                if b == b'\\' {
                    i += 1;
                } else if b == q
                    && (matches!(bytes.get(i + 1), Some(b',' | b']' | b')'))
                        || (complete && i + 1 == bytes.len()))
                {
                    quote = None;
                }
            }
            None => match b {
                b'\'' | b'"' => quote = Some(b),
                b'[' | b'(' => brackets.push(b),
                b']' | b')' => {
                    let opening = if b == b']' { b'[' } else { b'(' };
                    if brackets.pop() != Some(opening) {
                        return None;
                    }
                }
                b',' if brackets.is_empty() => {
                    fields.push(text.get(start..i)?);
                    start = i + 1;
                }
                _ => {}
            },
        }
        i += 1;
    }
    fields.push(text.get(start.min(text.len())..)?);
    Some(TopLevelSplit {
        fields,
        balanced: brackets.is_empty() && quote.is_none(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "59,2,True,'',0,False,['Stepper Axis 1', 'Stepper Axis 2', 'Stepper Axis 3', 'Servo Axis 4', 'Servo Axis 5', 'Servo Axis 6'],['Niryo Stepper', 'Niryo Stepper', 'Niryo Stepper', 'DXL XL-430', 'DXL XL-430', 'DXL XL-320'],(34, 34, 37, 43, 45, 37),(0.0, 0.0, 0.0, 11.3, 11.2, 7.9),(0, 0, 0, 0, 0, 0)";

    #[test]
    fn niryos_sample_parses_and_is_what_nominal_writes() {
        let split = split_top_level(SAMPLE, true).unwrap();
        assert!(split.balanced);
        let fields: Vec<String> = split.fields.iter().map(|f| (*f).to_owned()).collect();
        let status = HardwareStatus::from_fields(&fields).unwrap();
        assert_eq!(status, HardwareStatus::nominal());
        assert_eq!(HardwareStatus::nominal().to_fields().join(","), SAMPLE);
    }

    #[test]
    fn messages_with_commas_quotes_and_apostrophes_survive() {
        let status = HardwareStatus {
            error_message: "Motor 2 can't move, check cable".to_owned(),
            connection_up: false,
            calibration_needed: 1,
            motor_names: vec!["it's".to_owned(), "a \"b\", c".to_owned()],
            temperatures_c: vec![40],
            voltages_v: vec![],
            ..HardwareStatus::nominal()
        };
        let fields = status.to_fields();
        assert_eq!(fields[8], "(40,)");
        assert_eq!(fields[9], "()");
        let wire = fields.join(",");
        let split = split_top_level(&wire, true).unwrap();
        assert_eq!(split.fields.len(), HardwareStatus::FIELD_COUNT, "{wire}");
        let back: Vec<String> = split.fields.iter().map(|f| (*f).to_owned()).collect();
        assert_eq!(HardwareStatus::from_fields(&back).unwrap(), status);
    }

    #[test]
    fn bad_fields_are_named() {
        let mut fields = HardwareStatus::nominal().to_fields();
        fields[2] = "yes".to_owned();
        assert_eq!(
            HardwareStatus::from_fields(&fields),
            Err(AnswerError::Field {
                index: 2,
                text: "yes".to_owned()
            })
        );
        assert!(HardwareStatus::from_fields(&fields[..5]).is_err());
        assert!(split_top_level("1,2)", true).is_none());
        assert!(!split_top_level("1,[2", true).unwrap().balanced);
        assert!(!split_top_level("1,'ab'", false).unwrap().balanced);
        assert!(split_top_level("1,'ab'", true).unwrap().balanced);
    }
}
