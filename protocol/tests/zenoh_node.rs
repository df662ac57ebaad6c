//! The typed Zenoh layer over real sessions on loopback.

use crate::arbitrary::G;
use pillow_protocol::edge_to_host::{Hello, HelloRequest};
use pillow_protocol::host_to_edge::Heartbeat;
use pillow_protocol::node::{Liveliness, ZenohArgs, open};
use pillow_protocol::*;
use std::time::Duration;
use tokio::time::timeout;

const T: Duration = Duration::from_secs(10);

fn free_port() -> u16 {
    pillow_protocol::node::free_loopback_port().unwrap()
}

#[test]
fn free_ports_lie_below_the_ephemeral_range_and_differ() {
    let (a, b) = (free_port(), free_port());
    assert_ne!(a, b);
    for p in [a, b] {
        assert!((20_000..32_768).contains(&p), "{p}");
        std::net::TcpListener::bind(("127.0.0.1", p)).expect("the port is free");
    }
}

async fn pair() -> (pillow_protocol::node::Node, pillow_protocol::node::Node) {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let a = timeout(T, open(&ZenohArgs::loopback_peer(vec![ep.clone()], vec![])))
        .await
        .unwrap()
        .unwrap();
    let b = timeout(T, open(&ZenohArgs::loopback_peer(vec![], vec![ep])))
        .await
        .unwrap()
        .unwrap();
    (a, b)
}

#[tokio::test(flavor = "multi_thread")]
async fn publish_subscribe_query_and_liveliness() {
    let (a, b) = pair().await;
    let robot = RobotId::new("zt-1").unwrap();

    // liveliness: b watches, a declares, then a's token goes away
    let watcher = timeout(T, b.watch_liveliness(&robot.alive(Role::Edge)))
        .await
        .unwrap()
        .unwrap();
    let token = timeout(T, a.liveliness_token(&robot.alive(Role::Edge)))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        timeout(T, watcher.recv()).await.unwrap().unwrap(),
        Liveliness::Alive(robot.alive(Role::Edge))
    );

    // pub/sub, and a malformed payload arrives as a decode error, not a panic
    let sub = timeout(T, b.subscribe::<Heartbeat>(&robot.edge_heartbeat()))
        .await
        .unwrap()
        .unwrap();
    let publisher = timeout(T, a.publisher::<Heartbeat>(&robot.edge_heartbeat(), false))
        .await
        .unwrap()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await; // let the subscription propagate
    let hb = G::new(5).heartbeat();
    timeout(T, publisher.put(&hb)).await.unwrap().unwrap();
    assert_eq!(timeout(T, sub.recv()).await.unwrap().unwrap().unwrap(), hb);
    timeout(T, a.session().put(robot.edge_heartbeat(), vec![1u8, 2, 3]))
        .await
        .unwrap()
        .unwrap();
    assert!(matches!(
        timeout(T, sub.recv()).await.unwrap().unwrap(),
        Err(DecodeError::TooShort { len: 3 })
    ));

    // query / reply
    let hello = G::new(6).hello();
    let served = hello.clone();
    let queryable = timeout(T, a.queryable::<HelloRequest>(&robot.edge_hello()))
        .await
        .unwrap()
        .unwrap();
    let server = tokio::spawn(async move {
        let q = queryable.recv().await.unwrap();
        assert_eq!(q.request.as_ref().unwrap(), &HelloRequest {});
        q.reply(&served).await.unwrap();
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let got: Hello = timeout(
        T,
        b.query(&robot.edge_hello(), &HelloRequest {}, Duration::from_secs(5)),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(got, hello);
    timeout(T, server).await.unwrap().unwrap();

    // a query nobody answers names the key
    let err = timeout(
        T,
        b.query::<HelloRequest, Hello>(
            "pillow/nobody/edge/hello",
            &HelloRequest {},
            Duration::from_millis(300),
        ),
    )
    .await
    .unwrap()
    .unwrap_err();
    assert!(err.to_string().contains("pillow/nobody/edge/hello"), "{err}");

    // liveliness seen now, then gone when the token is dropped
    let alive = timeout(T, b.alive_now(&keys::all_alive_pattern(), Duration::from_secs(2)))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(alive, vec![robot.alive(Role::Edge)]);
    drop(token);
    assert_eq!(
        timeout(T, watcher.recv()).await.unwrap().unwrap(),
        Liveliness::Gone(robot.alive(Role::Edge))
    );
    a.close().await;
    b.close().await;
}

#[test]
fn flags_build_a_config() {
    let args = ZenohArgs::loopback_peer(
        vec!["tcp/127.0.0.1:7447".into()],
        vec!["tcp/10.0.0.2:7447".into()],
    );
    let config = args.to_config().unwrap();
    let text = format!("{config}");
    assert!(text.contains("10.0.0.2:7447"), "{text}");
    let bad = ZenohArgs {
        config: Some("/nonexistent/zenoh.json5".into()),
        ..ZenohArgs::default()
    };
    let err = bad.to_config().unwrap_err().to_string();
    assert!(err.contains("/nonexistent/zenoh.json5"), "{err}");
}
