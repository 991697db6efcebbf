//! What the end-to-end test binaries of firmware-sim share: the binary under test, the
//! open-sky scenario and the homing flight over it, a link a test can tamper with, scratch
//! files, a tlog's frames, loopback ports, split-mode processes, and waiting for a child with a deadline.
//! Each test binary uses a part of it.
#![allow(dead_code)]

use firmware_sim::link::{Direction, FaultStats, Faults, Link, LinkError, MemoryLink};
use firmware_sim::sim::{Computer, Flight, Model};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use world::scenario::Scenario;

/// The `firmware-sim` binary, with backtraces off (errors must be one line regardless).
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_firmware-sim"));
    c.env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE");
    c
}

/// A scenario without radars: the homing brain flies it to the end.
pub fn open_sky() -> &'static str {
    concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/open-sky.toml")
}

/// The flags of a command flying the homing brain over the open sky.
pub fn homing() -> [&'static str; 4] {
    ["--model", "homing", "--scenario", open_sky()]
}

/// The homing brain over the open sky, episode `seed` (also the seed of wind, noise and
/// faults), lock-step in memory, no faults, unsigned.
pub fn homing_flight(seed: u64) -> Flight {
    let scenario = Scenario::resolve(open_sky()).expect("open-sky scenario");
    Flight {
        seed,
        ..Flight::new(scenario, Computer::Host(Model::Homing))
    }
}

/// Every frame of a tlog, in order.
pub fn frames(tlog: &[u8]) -> Vec<firmware_sim::wire::Frame> {
    firmware_sim::tlog::parse(tlog)
        .expect("tlog structure")
        .into_iter()
        .flat_map(|(_, p)| firmware_sim::wire::decode_datagram(p).frames)
        .collect()
}

/// What a test does to the datagrams a [`Tampered`] link carries.
pub trait Tamper {
    /// The link's name in the report.
    const NAME: &'static str;
    /// Edits a tick's datagrams in `dir` before the link carries them.
    fn before(&mut self, _dir: Direction, _datagrams: &mut Vec<Vec<u8>>) {}
    /// Edits what arrived at the other end.
    fn after(&mut self, _dir: Direction, _arrived: &mut Vec<Vec<u8>>) {}
}

/// An in-memory link without faults, with a test's [`Tamper`] on it.
pub struct Tampered<T> {
    inner: MemoryLink,
    /// What the test does, and what it counted.
    pub tamper: T,
}

impl<T: Tamper> Tampered<T> {
    /// `tamper` on a clean memory link seeded with `seed`.
    pub fn new(tamper: T, seed: u64) -> Tampered<T> {
        Tampered {
            inner: MemoryLink::new(Faults::default(), seed).unwrap(),
            tamper,
        }
    }
}

impl<T: Tamper> Link for Tampered<T> {
    fn carry(
        &mut self,
        dir: Direction,
        mut datagrams: Vec<Vec<u8>>,
    ) -> Result<Vec<Vec<u8>>, LinkError> {
        self.tamper.before(dir, &mut datagrams);
        let mut arrived = self.inner.carry(dir, datagrams)?;
        self.tamper.after(dir, &mut arrived);
        Ok(arrived)
    }

    fn fault_stats(&self) -> (FaultStats, FaultStats) {
        self.inner.fault_stats()
    }

    fn name(&self) -> &'static str {
        T::NAME
    }
}

/// `name` in this test process's own scratch directory.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("firmware-sim-tests-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// A UDP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    let s = UdpSocket::bind("127.0.0.1:0").unwrap();
    s.local_addr().unwrap().port()
}

/// A script of the repository's `tools/`.
pub fn tool(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tools")
        .join(name)
}

/// Whether `python3` can import pymavlink (the tests that need it skip otherwise).
pub fn has_pymavlink() -> bool {
    Command::new("python3")
        .args(["-c", "import pymavlink"])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Whether pymavlink is there; if not, says that `tool` is not exercised (the test then
/// passes without it).
pub fn has_pymavlink_or_say(tool: &str) -> bool {
    let there = has_pymavlink();
    if !there {
        eprintln!("python3 with pymavlink not available: {tool} not exercised");
    }
    there
}

/// The binary started with `args`, stdout and stderr captured.
pub fn spawn(args: &[&str]) -> Child {
    bin()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn firmware-sim")
}

/// Waits for `c` at most `limit`, killing it on expiry (then the test fails).
pub fn finish(mut c: Child, limit: Duration, what: &str) -> Output {
    let deadline = Instant::now() + limit;
    loop {
        if c.try_wait().unwrap().is_some() {
            return c.wait_with_output().unwrap();
        }
        if Instant::now() > deadline {
            let _ = c.kill();
            let o = c.wait_with_output().unwrap();
            panic!(
                "{what} did not finish within {limit:?}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A split-mode process (`vehicles` or `companion` with its own flags in `args`) flying the
/// homing brain over the open-sky scenario at `speedup`.
pub fn homing_side(speedup: &str, args: &[&str]) -> Child {
    let mut all = args.to_vec();
    all.extend(homing());
    all.extend(["--speedup", speedup]);
    spawn(&all)
}

/// The JSON report of a process that must end successfully within `limit`.
pub fn report(c: Child, limit: Duration, what: &str) -> serde_json::Value {
    let o = finish(c, limit, what);
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{what}: {e}: {}", String::from_utf8_lossy(&o.stdout)))
}
