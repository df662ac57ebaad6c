//! Every message survives encode → decode unchanged (property test over seeds).

use crate::arbitrary::G;
use pillow_protocol::camera::RgbdFrameView;
use pillow_protocol::edge_to_host::HelloRequest;
use pillow_protocol::sim::TruthRequest;
use pillow_protocol::{Message, decode, encode};
use proptest::prelude::*;
use serde::de::DeserializeOwned;
use std::fmt::Debug;

fn rt<M: Message + DeserializeOwned + PartialEq + Debug>(m: M) {
    let bytes = encode(&m).unwrap();
    let back: M = decode(&bytes).unwrap();
    assert_eq!(back, m);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 200,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0c0de_c5eed),
        ..ProptestConfig::default()
    })]
    #[test]
    fn every_message_round_trips(seed in any::<u64>()) {
        let mut g = G::new(seed);
        rt(g.hello());
        rt(HelloRequest {});
        rt(g.command());
        rt(g.heartbeat());
        rt(g.status());
        rt(g.joints());
        rt(g.frame());
        rt(g.capture());
        rt(g.observation());
        rt(g.task());
        rt(g.task_reply());
        rt(g.progress());
        rt(g.sim_reset());
        rt(g.sim_reply());
        rt(TruthRequest {});
        rt(g.truth());
    }

    #[test]
    fn frame_view_reads_the_owned_encoding(seed in any::<u64>()) {
        let frame = G::new(seed).frame();
        let bytes = encode(&frame).unwrap();
        let view: RgbdFrameView<'_> = decode(&bytes).unwrap();
        prop_assert_eq!(view, frame.view());
        prop_assert_eq!(&encode(&view).unwrap(), &bytes);
        let depth = view.depth_units().unwrap();
        prop_assert_eq!(depth.len(), frame.intrinsics.pixel_count());
    }
}
