//! `skycover mavlink` against a fleet of simulated PX4 vehicles on real MAVLink
//! (scripts/mavlink-fleet.py, pymavlink: a second MAVLink implementation, and a second WGS84
//! conversion): 19 vehicles and the ground station as the sink, 200 periods of 0.2 s, 5% of
//! the reports lost, one vehicle switched out of offboard mode and one falling silent. Scored on
//! the simulator's true positions, against the same planner's closed-loop batch run.

use crate::common;
use serde_json::Value;
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Command, Stdio};

const VEHICLES: usize = 19;
const PERIODS: usize = 200;
const ORIGIN: &str = "47.3977,8.5456,488";
/// The vehicle switched to position-hold mode and the one that falls silent, and when (periods
/// of the simulator's clock, which starts about 10 periods before the bridge's first).
const LEAVES: (u8, u32) = (5, 70);
const DROPS: (u8, u32) = (7, 130);

fn pymavlink_present() -> bool {
    common::runs("python3", &["-c", "import pymavlink"])
}

/// A run of VEHICLES free consecutive UDP ports on the loopback, never the same run twice in
/// one test binary (the tests run side by side).
fn free_ports() -> u16 {
    use std::sync::atomic::{AtomicU16, Ordering};
    static NEXT: AtomicU16 = AtomicU16::new(21000);
    loop {
        let base = NEXT.fetch_add(VEHICLES as u16 + 3, Ordering::SeqCst);
        assert!(
            base < 60000,
            "no {VEHICLES} free consecutive UDP ports on 127.0.0.1"
        );
        let ok: Vec<_> = (0..VEHICLES as u16)
            .map_while(|i| UdpSocket::bind(("127.0.0.1", base + i)).ok())
            .collect();
        if ok.len() == VEHICLES {
            return base;
        }
    }
}

/// Which UAVs are not connected to the sink (entry 0) over links of at most r_c: a breadth-first
/// search written here, apart from the model's Dijkstra.
fn disconnected(positions: &[Value], r_c: f64) -> Vec<usize> {
    let p: Vec<(f64, f64)> = positions
        .iter()
        .map(|q| (q[0].as_f64().unwrap(), q[1].as_f64().unwrap()))
        .collect();
    let mut seen = vec![false; p.len()];
    seen[0] = true;
    let mut stack = vec![0];
    while let Some(i) = stack.pop() {
        for j in 0..p.len() {
            if !seen[j] && ((p[i].0 - p[j].0).powi(2) + (p[i].1 - p[j].1).powi(2)).sqrt() <= r_c {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    (0..p.len()).filter(|&k| !seen[k]).collect()
}

fn batch_coverage(dir: &Path) -> Vec<f64> {
    let out = common::cli(
        dir,
        &[
            "run",
            "paper-n20",
            "--planners",
            "convex",
            "--episodes",
            "1",
            "--out",
            "batch",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("batch/steps.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "coverage_interest")
        .unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

/// Fly the simulated fleet through `skycover mavlink` in `dir` (its period log in log.jsonl):
/// the bridge's and the fleet's outputs.
fn fly(
    dir: &Path,
    fleet_args: &[&str],
    bridge_args: &[&str],
) -> (std::process::Output, std::process::Output) {
    let scenario = common::cli(dir, &["scenario", "paper-n20"]);
    assert!(scenario.status.success());
    std::fs::write(dir.join("scenario.json"), &scenario.stdout).unwrap();
    let base = free_ports();
    let fleet_script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/mavlink-fleet.py");
    let fleet = Command::new("python3")
        .arg(&fleet_script)
        .args(["--scenario", "scenario.json", "--origin", ORIGIN])
        .args(["--base-port", &base.to_string(), "--period-s", "0.2"])
        .args(["--duration-s", "120"])
        .args(fleet_args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(1));
    let mut args: Vec<String> = [
        "mavlink",
        "paper-n20",
        "--origin",
        ORIGIN,
        "--period-s",
        "0.2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(["--log", "log.jsonl", "--wait-s", "1"].map(String::from));
    args.extend(bridge_args.iter().map(|s| s.to_string()));
    for i in 0..VEHICLES as u16 {
        args.extend(["--connect".into(), format!("udpout:127.0.0.1:{}", base + i)]);
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let bridge = common::cli(dir, &refs);
    // SAFETY: signalling our own child process.
    unsafe {
        libc::kill(fleet.id() as i32, libc::SIGTERM);
    }
    (bridge, fleet.wait_with_output().unwrap())
}

#[test]
fn a_simulated_px4_fleet_flies_through_the_bridge() {
    if !common::outside_tool(
        pymavlink_present(),
        "pymavlink",
        "python3 -m pip install pymavlink",
        "the MAVLink bridge against a simulated fleet",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let leave = format!("{}:{}", LEAVES.0, LEAVES.1);
    let drop = format!("{}:{}", DROPS.0, DROPS.1);
    let fleet_args = [
        "--drop",
        "0.05",
        "--seed",
        "3",
        "--leave-offboard",
        &leave,
        "--dropout",
        &drop,
    ];
    let periods = PERIODS.to_string();
    let bridge_args = ["--periods", &periods, "--finish", "land"];
    let (bridge, fleet_out) = fly(dir.path(), &fleet_args, &bridge_args);
    let stderr = String::from_utf8_lossy(&bridge.stderr);
    assert!(bridge.status.success(), "bridge failed: {stderr}");
    let summary: Value = serde_json::from_slice(&bridge.stdout).unwrap();
    let sim: Value = serde_json::from_slice(&fleet_out.stdout)
        .unwrap_or_else(|e| panic!("fleet: {e}: {}", String::from_utf8_lossy(&fleet_out.stderr)));
    // A period before the fleet is first heard (a loaded machine) is idle, not planned.
    let (planned, idle) = (
        summary["periods"].as_u64().unwrap(),
        summary["idle_periods"].as_u64().unwrap(),
    );
    assert!(planned + idle == PERIODS as u64 && idle <= 3, "{summary}");
    assert_eq!(summary["vehicles"], VEHICLES as u64, "{summary}");
    assert_eq!(summary["failed_periods"], 0, "{summary}");
    assert_eq!(summary["setpoints_to_uncommandable"], 0, "{summary}");
    // The vehicles obeyed set-points, and none came more than one heartbeat after the switch
    // out of offboard.
    assert!(sim["setpoints"].as_u64().unwrap() > 5000, "{sim}");
    assert_eq!(sim["setpoints_not_commandable_after_heartbeat"], 0, "{sim}");
    // `--finish land` lands every vehicle still commanded: all but the one out of offboard and
    // the silent one.
    assert_eq!(sim["landing"], VEHICLES as u64 - 2, "{sim}");

    let log: Vec<Value> = std::fs::read_to_string(dir.path().join("log.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(log.len(), PERIODS);
    let has = |r: &Value, key: &str, id: &str| r[key].as_array().unwrap().iter().any(|v| v == id);
    // The silent vehicle is reported lost within 2 periods of its last report, once.
    let dropped = format!("v{}", DROPS.0);
    let last_seen = log
        .iter()
        .filter(|r| has(r, "ids", &dropped))
        .map(|r| r["period"].as_u64().unwrap())
        .max()
        .unwrap();
    let lost: Vec<u64> = log
        .iter()
        .filter(|r| {
            r["events"]
                .as_array()
                .unwrap()
                .iter()
                .any(|e| e["event"] == "lost" && e["uav_id"] == dropped.as_str())
        })
        .map(|r| r["period"].as_u64().unwrap())
        .collect();
    assert_eq!(lost.len(), 1, "{lost:?}");
    assert!(
        lost[0] <= last_seen + 2,
        "lost at {} after last seen at {last_seen}",
        lost[0]
    );
    assert!(
        last_seen < PERIODS as u64 - 50,
        "the dropout came too late to test: {last_seen}"
    );
    // The vehicle out of offboard is planned with, never commanded, from its switch on.
    let held = format!("v{}", LEAVES.0);
    let first_held = log
        .iter()
        .position(|r| has(r, "not_commanded", &held))
        .unwrap();
    assert!(log[first_held..]
        .iter()
        .all(|r| has(r, "not_commanded", &held) && has(r, "ids", &held)));
    assert!(first_held > 20, "switched too early to test: {first_held}");

    // Scored on the true positions: connected every period before anything went wrong, and at
    // the end every commanded vehicle connected again.
    let r_c = 160.0;
    for r in &log[..first_held] {
        let t = r["truth_positions"]
            .as_array()
            .expect("the simulator sends its truth");
        assert!(
            disconnected(t, r_c).is_empty(),
            "period {}: {:?}",
            r["period"],
            disconnected(t, r_c)
        );
    }
    for r in &log[PERIODS - 20..] {
        let t = r["truth_positions"].as_array().unwrap();
        let ids = r["truth_ids"].as_array().unwrap();
        let cut: Vec<&Value> = disconnected(t, r_c)
            .into_iter()
            .map(|k| &ids[k])
            .filter(|id| **id != held.as_str())
            .collect();
        assert!(
            cut.is_empty(),
            "period {}: commanded vehicles cut off: {cut:?}",
            r["period"]
        );
    }
    // Coverage of the true positions against the same planner in the batch's closed loop, over
    // the periods before the switch (the same swarm doing the same job).
    let batch = batch_coverage(dir.path());
    let truth: Vec<f64> = log
        .iter()
        .map(|r| r["truth"]["coverage_interest"].as_f64().unwrap())
        .collect();
    let k = first_held.min(batch.len());
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ratio = mean(&truth[..k]) / mean(&batch[..k]);
    assert!(
        ratio > 0.95 && ratio < 1.05,
        "bridge / batch coverage over {k} periods: {ratio:.3}"
    );
}

/// GET `path` of a local server: the status and the body.
fn get(port: u16, path: &str) -> (u16, String) {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let code = text.split_whitespace().nth(1).unwrap().parse().unwrap();
    let body = text
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (code, body)
}

#[test]
fn with_service_the_fleet_is_one_of_the_services_swarms() {
    if !common::outside_tool(
        pymavlink_present(),
        "pymavlink",
        "python3 -m pip install pymavlink",
        "the MAVLink bridge planning through a service",
    ) {
        return;
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut server = Command::new(env!("CARGO_BIN_EXE_skycover"))
        .args(["serve", "--addr", &format!("127.0.0.1:{port}")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let up = (0..200).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(50));
        std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
    });
    assert!(up, "the service did not start");
    let dir = tempfile::tempdir().unwrap();
    let url = format!("http://127.0.0.1:{port}");
    let (bridge, _) = fly(
        dir.path(),
        &["--seed", "5", "--leave-offboard", "4:15"],
        &[
            "--periods",
            "40",
            "--service",
            &url,
            "--swarm-id",
            "field-team",
        ],
    );
    let (code, metrics) = get(port, "/v1/swarms/field-team/metrics");
    let _ = server.kill();
    let _ = server.wait();
    assert!(
        bridge.status.success(),
        "{}",
        String::from_utf8_lossy(&bridge.stderr)
    );
    let summary: Value = serde_json::from_slice(&bridge.stdout).unwrap();
    // A loaded machine may start the simulated fleet a period late: that period has no vehicle
    // to plan for (idle), and every other one is planned.
    let (planned, idle) = (
        summary["periods"].as_u64().unwrap(),
        summary["idle_periods"].as_u64().unwrap(),
    );
    assert!(planned + idle == 40 && idle <= 3, "{summary}");
    assert_eq!(summary["failed_periods"], 0, "{summary}");
    assert_eq!(code, 200, "{metrics}");
    let m: Value = serde_json::from_str(&metrics).unwrap();
    // Every planned period was one call of the swarm (the service keeps its last calls as
    // history).
    assert_eq!(m["calls"], planned, "{m}");
    assert_eq!(
        m["last_positions"].as_array().unwrap().len(),
        VEHICLES + 1,
        "{m}"
    );
    // The vehicle out of offboard was sent as holding, and the service answered it hover.
    let log: Vec<Value> = std::fs::read_to_string(dir.path().join("log.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(log.iter().any(|r| r["not_commanded"]
        .as_array()
        .unwrap()
        .iter()
        .any(|v| v == "v4")));
    assert!(log
        .iter()
        .all(|r| r["planned"]["coverage_interest"].as_f64().unwrap() > 0.0));
}
