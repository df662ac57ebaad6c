//! Every message type's decoder, on arbitrary bytes: as a whole envelope, and as a body behind
//! a correct header (so the fuzzer reaches postcard, past the checksum).
#![no_main]

use libfuzzer_sys::fuzz_target;
use pillow_protocol::camera::{CaptureRequest, RgbdFrameView};
use pillow_protocol::edge_to_host::{CommandStatus, Hello, HelloRequest, JointState};
use pillow_protocol::envelope::decode_body;
use pillow_protocol::host_to_edge::{Command, Heartbeat};
use pillow_protocol::operator::{TaskProgress, TaskReply, TaskRequest};
use pillow_protocol::sim::{SimReset, SimResetReply, Truth, TruthRequest};
use pillow_protocol::vision::Observation;
use pillow_protocol::decode;

macro_rules! all {
    ($f:ident, $data:expr) => {{
        let _ = $f::<Hello>($data);
        let _ = $f::<HelloRequest>($data);
        let _ = $f::<Command>($data);
        let _ = $f::<Heartbeat>($data);
        let _ = $f::<CommandStatus>($data);
        let _ = $f::<JointState>($data);
        let _ = $f::<RgbdFrameView<'_>>($data);
        let _ = $f::<CaptureRequest>($data);
        let _ = $f::<Observation>($data);
        let _ = $f::<TaskRequest>($data);
        let _ = $f::<TaskReply>($data);
        let _ = $f::<TaskProgress>($data);
        let _ = $f::<SimReset>($data);
        let _ = $f::<SimResetReply>($data);
        let _ = $f::<TruthRequest>($data);
        let _ = $f::<Truth>($data);
    }};
}

fuzz_target!(|data: &[u8]| {
    all!(decode, data);
    all!(decode_body, data);
});
