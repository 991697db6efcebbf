//! The vehicles are no reflector: a flood of 13-byte unsigned `PARAM_REQUEST_LIST` on the
//! `--gcs` mirror of a lock-step run draws at most 4 bytes of answers per byte sent (it drew
//! 296 B per request from two PX4 vehicles, 444 B from two ArduPlanes: 23x to 34x). Loopback,
//! a bounded number of datagrams; the mirror's copies of logged frames (the mirror's purpose,
//! not answers) are not counted.

mod common;
use common::*;
use firmware_sim::mavlink::dialects::common::{MavMessage, PARAM_REQUEST_LIST_DATA};
use firmware_sim::wire::{self, decode_datagram};
use std::net::UdpSocket;
use std::process::Stdio;
use std::time::Duration;

#[test]
fn a_request_flood_on_the_mirror_draws_at_most_four_times_its_bytes() {
    for autopilot in ["px4", "ardupilot"] {
        let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
        gcs.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let port = gcs.local_addr().unwrap().port();
        let sim = bin()
            .args(["run", "--json", "--autopilot", autopilot])
            .args(homing())
            .args(["--gcs", &format!("udpout:127.0.0.1:{port}")])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let request = wire::encode(
            wire::header(255, 190, 0),
            &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 0,
                target_component: 0,
            }),
        );
        assert_eq!(request.len(), 13);
        let (mut sent, mut answered, mut requests) = (0usize, 0usize, 0u32);
        let mut buf = [0u8; 2048];
        // Until the run ends (its mirror falls silent), at most 60,000 requests.
        while let Ok((n, from)) = gcs.recv_from(&mut buf) {
            for f in decode_datagram(&buf[..n]).frames {
                if matches!(f.msg, MavMessage::PARAM_VALUE(_)) {
                    answered += f.bytes.len();
                }
            }
            for _ in 0..4 {
                if requests < 60_000 {
                    let _ = gcs.send_to(&request, from);
                    sent += request.len();
                    requests += 1;
                }
            }
        }
        let o = finish(sim, Duration::from_secs(120), "the flooded run");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert!(requests > 1000, "{autopilot}: {requests} requests");
        assert!(
            answered > 0,
            "{autopilot}: the ground station is still answered"
        );
        assert!(
            answered <= 4 * sent,
            "{autopilot}: {answered} B of answers for {sent} B of requests"
        );
        assert!(r["gcs_answered"].as_u64().unwrap() > 0, "{r}");
    }
}
