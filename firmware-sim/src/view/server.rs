//! The view's local web server (`tiny_http`, synchronous, one thread per request, bound
//! to the address it is given, 127.0.0.1 by default): the page with its script and the
//! mission so far inlined (so the first paint needs no second request and no network:
//! nothing is fetched from outside), the record as JSON (`/mission.json`) and GeoJSON
//! (`/mission.geojson`), and the updates of a live mission as server-sent events
//! (`/events`): every [`UPDATE_MS`] what was added since the page's cursor, until the
//! mission's end. The mission itself is fed into a [`Live`] by whoever flies or reads it.

use super::geojson::geojson;
use super::record::{Cursor, MissionRecord};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

/// Period of the live updates, ms (10 Hz).
pub const UPDATE_MS: u64 = 100;

/// The page and its script, embedded in the binary.
const PAGE: &str = include_str!("page/index.html");
const SCRIPT: &str = include_str!("page/view.js");

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address could not be bound.
    #[error("view server on {addr}: {reason}")]
    Bind {
        /// The address.
        addr: String,
        /// What the server said.
        reason: String,
    },
}

/// A mission record being filled (a live run) or filled once (a tlog), shared with the
/// server's threads.
#[derive(Debug)]
pub struct Live {
    record: Mutex<MissionRecord>,
    /// The Unix time of mission time 0, ms (a live run), for the page's lag.
    wall_start_ms: Option<f64>,
}

impl Live {
    /// A record to serve; `wall_start_ms` for a live run paced to the wall clock.
    pub fn new(record: MissionRecord, wall_start_ms: Option<f64>) -> Arc<Live> {
        Arc::new(Live {
            record: Mutex::new(record),
            wall_start_ms,
        })
    }

    /// Runs `f` on the record (a poisoned lock still holds a consistent record: every
    /// update is one push).
    pub fn with<R>(&self, f: impl FnOnce(&mut MissionRecord) -> R) -> R {
        f(&mut self.record.lock().unwrap_or_else(PoisonError::into_inner))
    }

    /// Takes one tick's frames at mission time `t_us`.
    pub fn push(&self, t_us: u64, frames: &[Vec<u8>]) {
        self.with(|r| {
            for f in frames {
                r.push(t_us, f);
            }
            r.last_s = r.last_s.max(t_us as f64 / 1e6);
        });
    }

    fn page(&self) -> String {
        let data = self.with(|r| serde_json::to_string(r).unwrap_or_default());
        let config = serde_json::json!({
            "live": self.wall_start_ms.is_some(),
            "wall_start_ms": self.wall_start_ms,
            "update_ms": UPDATE_MS,
        });
        // JSON inside <script>: no `</` may close the element early.
        PAGE.replace("__SCRIPT__", SCRIPT)
            .replace("__CONFIG__", &config.to_string().replace("</", "<\\/"))
            .replace("__MISSION__", &data.replace("</", "<\\/"))
    }
}

/// Streams the live updates of one page to `w` as server-sent events, from `cursor`: every
/// [`UPDATE_MS`] what was added since, flushed at once, until the mission's end or the
/// page going away.
fn stream_updates(
    live: &Live,
    mut cursor: Cursor,
    mut w: impl std::io::Write,
) -> std::io::Result<()> {
    // The response head by hand: a streamed body without chunking, each event flushed as
    // it is written (a chunked encoder would hold events back until its buffer fills).
    w.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n",
    )?;
    w.flush()?;
    loop {
        std::thread::sleep(Duration::from_millis(UPDATE_MS));
        let (update, next, ended) = live.with(|r| (r.since(cursor), r.cursor(), r.end_s.is_some()));
        cursor = next;
        w.write_all(format!("data: {update}\n\n").as_bytes())?;
        w.flush()?;
        if ended {
            return Ok(());
        }
    }
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    // Both are ASCII constants of this file.
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|()| unreachable!("ASCII header"))
}

fn answer(live: &Arc<Live>, req: tiny_http::Request) {
    let url = req.url().to_string();
    let (path, query) = url.split_once('?').unwrap_or((&url, ""));
    let text = |body: String, kind: &str| {
        tiny_http::Response::from_string(body).with_header(header("Content-Type", kind))
    };
    // A page that went away mid-answer is no error of the mission's.
    let _ = match path {
        "/" | "/index.html" => req.respond(text(live.page(), "text/html; charset=utf-8")),
        "/mission.json" => req.respond(text(
            live.with(|r| serde_json::to_string(r).unwrap_or_default()),
            "application/json",
        )),
        "/mission.geojson" => req.respond(text(
            live.with(|r| geojson(r).to_string()),
            "application/geo+json",
        )),
        "/events" => {
            let n: Vec<usize> = query
                .strip_prefix("from=")
                .unwrap_or("")
                .split(',')
                .map(|x| x.parse().unwrap_or(0))
                .collect();
            let get = |i: usize| n.get(i).copied().unwrap_or(0);
            let cursor = Cursor {
                samples: get(0),
                events: get(1),
                decisions: get(2),
            };
            stream_updates(live, cursor, req.into_writer())
        }
        _ => req.respond(text("not found".into(), "text/plain").with_status_code(404)),
    };
}

/// A running view server.
pub struct ViewServer {
    /// The address it listens on (`127.0.0.1:PORT`).
    pub addr: std::net::SocketAddr,
}

/// Serves `live` on `addr` (`HOST:PORT`; port 0 picks a free one) from background
/// threads, for as long as the process runs.
pub fn serve(addr: &str, live: Arc<Live>) -> Result<ViewServer, ViewError> {
    let server = tiny_http::Server::http(addr).map_err(|e| ViewError::Bind {
        addr: addr.into(),
        reason: e.to_string(),
    })?;
    let bound = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| ViewError::Bind {
            addr: addr.into(),
            reason: "not an IP address".into(),
        })?;
    std::thread::spawn(move || {
        for req in server.incoming_requests() {
            let live = live.clone();
            std::thread::spawn(move || answer(&live, req));
        }
    });
    Ok(ViewServer { addr: bound })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader, Read, Write};
    use std::net::TcpStream;

    fn get(addr: std::net::SocketAddr, path: &str) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        write!(s, "GET {path} HTTP/1.0\r\nHost: x\r\n\r\n").unwrap();
        let mut body = String::new();
        s.read_to_string(&mut body).unwrap();
        body
    }

    fn record() -> MissionRecord {
        let s = world::scenario::Scenario::resolve("paper-3").unwrap();
        let start = s.episode(0).unwrap().state;
        MissionRecord::new("paper-3", 0, &start, mission_computer::Home::default())
    }

    #[test]
    fn the_page_inlines_its_script_and_the_mission_and_fetches_nothing_outside() {
        let live = Live::new(record(), None);
        let v = serve("127.0.0.1:0", live).unwrap();
        let page = get(v.addr, "/");
        assert!(
            page.starts_with("HTTP/1.1 200") || page.starts_with("HTTP/1.0 200"),
            "{page:.80}"
        );
        assert!(page.contains("\"scenario\":\"paper-3\""));
        assert!(!page.contains("__SCRIPT__") && !page.contains("__MISSION__"));
        for outside in ["http://", "https://", "//cdn", "src=\"//"] {
            assert!(!page.contains(outside), "{outside}");
        }
        assert!(get(v.addr, "/mission.geojson").contains("FeatureCollection"));
        assert!(get(v.addr, "/nope").contains("404"));
    }

    #[test]
    fn a_live_page_is_pushed_what_came_after_its_cursor_until_the_end() {
        let live = Live::new(record(), Some(0.0));
        let v = serve("127.0.0.1:0", live.clone()).unwrap();
        let mut s = TcpStream::connect(v.addr).unwrap();
        write!(s, "GET /events?from=0,0,0 HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        let mut lines = BufReader::new(s).lines();
        let statustext = |t: &str| {
            crate::wire::encode(
                crate::wire::header(1, 1, 0),
                &crate::wire::statustext(
                    mavlink::dialects::common::MavSeverity::MAV_SEVERITY_INFO,
                    t,
                ),
            )
        };
        live.push(50_000, &[statustext("clear step 1")]);
        let first = lines
            .by_ref()
            .map(|l| l.unwrap())
            .find(|l| l.starts_with("data: ") && l.contains("clear step 1"))
            .unwrap();
        assert!(first.contains("\"end_s\":null"));
        live.push(100_000, &[statustext("MISSION END success step 2")]);
        let last = lines
            .by_ref()
            .map(|l| l.unwrap())
            .find(|l| l.starts_with("data: ") && l.contains("MISSION END"))
            .unwrap();
        assert!(!last.contains("clear step 1"), "only what is new: {last}");
        assert!(last.contains("\"end_s\":0.1"));
    }
}
