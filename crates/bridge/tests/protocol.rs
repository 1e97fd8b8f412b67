//! The wire format, encoded and decoded both ways without Python.

use crest_bridge::protocol::{self, Hello, Reply, Request};

fn payload(frame: &[u8]) -> &[u8] {
    let n = u32::from_le_bytes(frame[..4].try_into().unwrap()) as usize;
    assert_eq!(n, frame.len() - 4, "length header");
    &frame[4..]
}

#[test]
fn requests_round_trip() {
    let action = [0.5f32, -1.25, f32::MAX];
    let reqs = [
        Request::Init { spec: r#"{"kind":"gym","id":"Pendulum-v1","overrides":[["g","9.81"]]}"# },
        Request::Reset { seed: Some(u64::MAX) },
        Request::Reset { seed: Some(0) },
        Request::Reset { seed: None },
        Request::Step { action: &action },
        Request::Step { action: &[] },
        Request::Snapshot,
        Request::Restore { state: b"\x80\x04pickled" },
        Request::Restore { state: &[] },
        Request::Close,
    ];
    let (mut buf, mut scratch) = (Vec::new(), Vec::new());
    for r in &reqs {
        protocol::encode_request(r, &mut buf);
        let back = protocol::decode_request(payload(&buf), &mut scratch).unwrap();
        assert_eq!(&back, r);
    }
}

#[test]
fn step_requests_are_clipped() {
    let mut buf = Vec::new();
    protocol::encode_step_clipped(&[3.0, -3.0, 0.25], &[-2.0, -1.0, 0.0], &[2.0, 1.0, 1.0], &mut buf);
    let mut scratch = Vec::new();
    assert_eq!(protocol::decode_request(payload(&buf), &mut scratch).unwrap(), Request::Step { action: &[2.0, -1.0, 0.25] });
}

#[test]
fn replies_round_trip() {
    let obs: Vec<u8> = [1.0f32, -0.0, 1e-30].iter().flat_map(|x| x.to_le_bytes()).collect();
    let hello = Hello {
        obs_low: vec![f32::NEG_INFINITY, -1.0, 0.0],
        obs_high: vec![f32::INFINITY, 1.0, 1.0],
        act_low: vec![-2.0],
        act_high: vec![2.0],
        max_episode_steps: 200,
        meta: r#"{"python":"3.11.7"}"#.into(),
    };
    let replies = [
        Reply::Hello(hello),
        Reply::Reset { obs: &obs, info: "{}" },
        Reply::Step {
            reward: -16.2736044,
            terminated: false,
            truncated: true,
            env_step_ns: 12_345,
            obs: &obs,
            info: r#"{"arrive_dest":true,"cost":1.0}"#,
        },
        Reply::State { bytes: b"\x80\x04state" },
        Reply::NoState { reason: "MetaDrive envs cannot be pickled" },
        Reply::Closed,
        Reply::Error { code: protocol::CODE_MISSING_PACKAGE, message: "Python package `metadrive` is not installed — ü" },
    ];
    let mut buf = Vec::new();
    for r in &replies {
        protocol::encode_reply(r, &mut buf);
        assert_eq!(&protocol::decode_reply(payload(&buf), 3).unwrap(), r);
    }
    let mut out = [0.0f32; 3];
    protocol::read_f32s(&obs, &mut out);
    assert_eq!(out, [1.0, -0.0, 1e-30]);
}

#[test]
fn truncated_or_unknown_replies_are_errors() {
    let mut buf = Vec::new();
    protocol::encode_reply(
        &Reply::Step { reward: 1.0, terminated: true, truncated: false, env_step_ns: 0, obs: &[0; 8], info: "{}" },
        &mut buf,
    );
    // The env said 2 values, the caller expects 3.
    assert!(protocol::decode_reply(payload(&buf), 3).unwrap_err().contains("too short"));
    assert!(protocol::decode_reply(b"Z", 0).unwrap_err().contains("unknown reply"));
    assert!(protocol::decode_reply(b"", 0).is_err());
    assert!(protocol::decode_reply(b"E\x03\xff\xfe", 0).unwrap_err().contains("UTF-8"));
}
