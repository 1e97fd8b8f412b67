//! The bridge's framed replies from a Python worker, and the MetaDrive info JSON they carry.
//! Input: one byte of observation length, then the payload.
#![no_main]
use crest_bridge::protocol::{Reply, decode_reply};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&n, payload)) = data.split_first() else { return };
    let info = match decode_reply(payload, n as usize) {
        Ok(Reply::Reset { info, .. }) | Ok(Reply::Step { info, .. }) => info,
        _ => return,
    };
    if let Ok(serde_json::Value::Object(m)) = serde_json::from_str::<serde_json::Value>(info) {
        let _ = crest_bridge::drive_info(&m);
        let _ = crest_bridge::metadrive_events(&m);
    }
    // The worker's side of the protocol, too.
    let mut action = Vec::new();
    let _ = crest_bridge::protocol::decode_request(payload, &mut action);
});
