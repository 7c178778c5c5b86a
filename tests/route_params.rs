//! `mavins run --route` with pymavlink as two ground stations and the built-in simulator
//! (`mavins-sitl`) as the autopilot: the ground stations see the autopilot's HEARTBEAT through
//! mavins, a COMMAND_LONG to the autopilot comes back as the autopilot's COMMAND_ACK to the
//! station that sent it only, nothing is delivered twice or loops between the two stations (an
//! impostor of the autopilot on the second one is not relayed, a flood from it is limited and the
//! autopilot's traffic keeps flowing), and our component (system 1,
//! component 97) answers PARAM_REQUEST_LIST with the whole table, PARAM_SET (refused without
//! `--allow-param-set`, applied with it for a live setting) and COMMAND_LONG with ACKs. With two
//! simulated vehicles behind the one autopilot link, the station sees both autopilots, its
//! command to vehicle 2 reaches vehicle 2's autopilot only, and our component of vehicle 2
//! (2/97) answers as vehicle 2.
//! Only 127.0.0.1, ports picked free at runtime, every wait bounded.

use std::collections::HashMap;
use std::process::{Child, Command, Stdio};

#[path = "support/pymavlink.rs"]
mod pymavlink;
#[path = "support/sitl_bin.rs"]
mod sitl_bin;
use sitl_bin::{free_udp_port, mavins, mavins_sitl, temp_dir};

/// The two ground stations (255/190 on the first `--gcs`, 254/190 on the second) in one
/// pymavlink process. argv: gcs1 port, gcs2 port, mode ("route" or "set").
/// Prints `key value` facts for the test to check.
const GCS: &str = r#"
import sys, time
from pymavlink import mavutil
p1, p2, mode = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
a = mavutil.mavlink_connection(f"udpout:127.0.0.1:{p1}", source_system=255, source_component=190)
b = mavutil.mavlink_connection(f"udpout:127.0.0.1:{p2}", source_system=254, source_component=190)
M = mavutil.mavlink
last_seq = {}
dups = {"a": 0, "b": 0}
seen = {"a": {}, "b": {}}
acks = {"a": [], "b": []}
params = {}
param_count = [None]
texts = []
hb97 = []
t_hb = [0.0]
def beat():
    if time.time() - t_hb[0] > 0.5:
        t_hb[0] = time.time()
        a.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        b.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if mode == "route":
            # An impostor of the autopilot on the second station's link: never relayed.
            mav = M.MAVLink(b, srcSystem=1, srcComponent=1)
            b.write(mav.heartbeat_encode(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4242, 0).pack(mav))
def pump(seconds):
    end = time.time() + seconds
    while time.time() < end:
        beat()
        got = False
        for name, c in (("a", a), ("b", b)):
            m = c.recv_match(blocking=False)
            if m is None:
                continue
            got = True
            t = m.get_type()
            if t == "BAD_DATA":
                continue
            src = (m.get_srcSystem(), m.get_srcComponent())
            key = (name, src, t)
            seq = m.get_seq()
            if last_seq.get(key) == seq:
                dups[name] += 1
            last_seq[key] = seq
            seen[name][src] = seen[name].get(src, 0) + 1
            if t == "HEARTBEAT" and src == (1, 1) and m.custom_mode == 4242:
                print(f"impostor_relayed {name}")
            if t == "COMMAND_ACK":
                acks[name].append((src, m.command, m.result, m.target_system, m.target_component))
            if name == "a" and t == "PARAM_VALUE" and src == (1, 97):
                params.setdefault(m.param_index, []).append((m.param_id, m.param_value))
                param_count[0] = m.param_count
            if name == "a" and t == "STATUSTEXT" and src == (1, 97):
                texts.append(m.text)
            if name == "a" and t == "HEARTBEAT" and src == (1, 97):
                hb97.append(time.time())
        if not got:
            time.sleep(0.002)
def wait_for(cond, seconds):
    end = time.time() + seconds
    while time.time() < end and not cond():
        pump(0.05)
    return cond()
ok = wait_for(lambda: seen["a"].get((1, 1), 0) > 0 and seen["a"].get((1, 97), 0) > 0, 40)
print("autopilot_seen", int(ok))
def ack_from(src, cmd):
    return [x for x in acks["a"] if x[0] == src and x[1] == cmd]
def param(name):
    for i, v in params.items():
        if v[-1][0] == name:
            return v[-1][1]
    return None
if mode == "route":
    a.mav.param_request_list_send(1, 97)
    wait_for(lambda: param_count[0] is not None and len(params) >= param_count[0], 20)
    pump(0.5)
    print("param_count", param_count[0])
    print("param_indices", len(params), sum(len(v) for v in params.values()), min(params) if params else -1, max(params) if params else -1)
    for i in sorted(params):
        print("param", i, params[i][0][0])
    a.mav.param_set_send(1, 97, b"DMN_HEARTBEAT_HZ", 4.0, M.MAV_PARAM_TYPE_REAL32)
    # The refusal's STATUSTEXT shares the text budget (2/s) with the estimator's texts: asked
    # again once after the daemon's own 5 s limit on refusal texts if the first was crowded out.
    if not wait_for(lambda: any("refused" in t for t in texts), 5.5):
        a.mav.param_set_send(1, 97, b"DMN_HEARTBEAT_HZ", 4.0, M.MAV_PARAM_TYPE_REAL32)
        wait_for(lambda: any("refused" in t for t in texts), 5)
    print("set_answer", param("DMN_HEARTBEAT_HZ"))
    print("refused_text", int(any("PARAM_SET DMN_HEARTBEAT_HZ refused" in t for t in texts)))
    a.mav.command_long_send(1, 1, M.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    wait_for(lambda: ack_from((1, 1), M.MAV_CMD_USER_1), 5)
    for x in ack_from((1, 1), M.MAV_CMD_USER_1):
        print("ap_ack", x[2], x[3], x[4])
    a.mav.command_long_send(1, 97, M.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
    a.mav.command_long_send(1, 97, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
    a.mav.command_long_send(1, 97, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0)
    wait_for(lambda: len(ack_from((1, 97), M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN)) > 0, 5)
    for cmd in (M.MAV_CMD_USER_1, M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN):
        for x in ack_from((1, 97), cmd):
            print("our_ack", cmd, x[2])
    # A flood from the second station: 5000 HEARTBEATs at once. The autopilot's traffic must
    # keep reaching the first station while it lasts and after.
    for _ in range(5000):
        b.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    n_ap = seen["a"].get((1, 1), 0)
    pump(1.5)
    print("ap_frames_after_flood", seen["a"].get((1, 1), 0) - n_ap)
else:
    a.mav.param_request_read_send(1, 97, b"DMN_HEARTBEAT_HZ", -1)
    wait_for(lambda: param("DMN_HEARTBEAT_HZ") is not None, 5)
    print("read_answer", param("DMN_HEARTBEAT_HZ"))
    a.mav.param_set_send(1, 97, b"DMN_HEARTBEAT_HZ", 4.0, M.MAV_PARAM_TYPE_REAL32)
    wait_for(lambda: param("DMN_HEARTBEAT_HZ") == 4.0, 5)
    print("set_answer", param("DMN_HEARTBEAT_HZ"))
    a.mav.param_set_send(1, 97, b"FLT_GYR_NS_RPS", 1.0, M.MAV_PARAM_TYPE_REAL32)
    pump(1.0)
    print("filter_answer", param("FLT_GYR_NS_RPS"))
    n0 = len(hb97)
    pump(3.0)
    print("hb97_per_s", (len(hb97) - n0) / 3.0)
print("dups", dups["a"], dups["b"])
print("a_saw_254", seen["a"].get((254, 190), 0), "b_saw_255", seen["b"].get((255, 190), 0))
print("b_acks_from_ap", len([x for x in acks["b"] if x[0] == (1, 1)]))
print("done")
"#;

struct Run {
    /// The ground stations' `key value…` lines.
    facts: HashMap<String, Vec<Vec<String>>>,
    /// The daemon's session summary (stdout) and log.
    summary: String,
    log: String,
}

impl Run {
    fn one(&self, key: &str) -> &[String] {
        match self.facts.get(key).map(Vec::as_slice) {
            Some([v]) => v,
            other => panic!("{key}: {other:?}\nlog:\n{}", self.log),
        }
    }
}

/// The simulator into `mavins run --route` with two udpin ground-station links, the pymavlink
/// stations in `mode`, then SIGINT and the summary.
fn run(mode: &str, extra: &[&str]) -> Run {
    run_with(GCS, mode, extra, &[])
}

/// [`run`] with another station script (same argv) and more `mavins-sitl` arguments.
fn run_with(script: &str, mode: &str, extra: &[&str], sitl_extra: &[&str]) -> Run {
    let dir = temp_dir("route", mode);
    let (ap, g1, g2) = (free_udp_port(), free_udp_port(), free_udp_port());
    let log_path = dir.join("daemon.log");
    let config = dir.join("daemon.toml");
    std::fs::write(&config, "[daemon]\nstatus_interval_s = 1.0\n").expect("config");
    let daemon = Command::new(mavins())
        .args(["run", "--autopilot", &format!("udpin:127.0.0.1:{ap}")])
        .args(["--gcs", &format!("udpin:127.0.0.1:{g1}")])
        .args(["--gcs", &format!("udpin:127.0.0.1:{g2}")])
        .arg("--route")
        .args(extra)
        .arg("--config")
        .arg(&config)
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log_path).expect("log file"))
        .spawn()
        .expect("start mavins run");
    let mut sitl: Child = Command::new(mavins_sitl())
        .args(["--udpout", &format!("127.0.0.1:{ap}")])
        .args([
            "--scenario",
            "static",
            "--duration",
            "120",
            "--speedup",
            "1",
        ])
        .args(sitl_extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start mavins-sitl");
    let out = pymavlink::run(script, &[&g1.to_string(), &g2.to_string(), mode]);
    let _ = sitl.kill();
    let _ = sitl.wait();
    let pid = daemon.id().to_string();
    let killed = Command::new("kill").args(["-INT", &pid]).status();
    assert!(killed.is_ok_and(|s| s.success()), "cannot send SIGINT");
    let done = daemon.wait_with_output().expect("daemon output");
    let log = std::fs::read_to_string(&log_path).unwrap_or_default();
    let mut facts: HashMap<String, Vec<Vec<String>>> = HashMap::new();
    for line in out.lines() {
        let mut it = line.split_whitespace().map(str::to_string);
        if let Some(k) = it.next() {
            facts.entry(k).or_default().push(it.collect());
        }
    }
    assert!(
        facts.contains_key("done"),
        "stations did not finish:\n{out}\nlog:\n{log}"
    );
    Run {
        facts,
        summary: String::from_utf8_lossy(&done.stdout).into_owned(),
        log,
    }
}

/// Numbers of the summary line "routing on link {link}…: A forwarded in, B forwarded out, C dropped, D not sendable".
fn routing_line(summary: &str, link: usize) -> [u64; 4] {
    let line = summary
        .lines()
        .find(|l| l.starts_with(&format!("routing on link {link}")))
        .unwrap_or_else(|| panic!("no routing line for link {link}:\n{summary}"));
    let nums: Vec<u64> = line
        .split_once(": ")
        .map(|(_, r)| r)
        .unwrap_or("")
        .split(", ")
        .filter_map(|p| p.split_whitespace().next()?.parse().ok())
        .collect();
    nums.try_into()
        .unwrap_or_else(|_| panic!("bad routing line {line}"))
}

/// Rows of `mavins config --params`: (name, key).
fn param_table() -> Vec<String> {
    let out = Command::new(mavins())
        .args(["config", "--params"])
        .output()
        .expect("mavins config --params");
    assert!(out.status.success());
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .skip(2)
        .map(str::to_string)
        .collect()
}

#[test]
fn routing_parameters_and_commands_with_two_ground_stations() {
    let r = run("route", &[]);
    assert_eq!(r.one("autopilot_seen"), ["1"], "log:\n{}", r.log);
    // GCS → autopilot → GCS: the simulator's ACK (UNSUPPORTED = 3) for 255/190, exactly once.
    assert_eq!(
        r.facts.get("ap_ack").map(Vec::len),
        Some(1),
        "{:?}",
        r.facts
    );
    assert_eq!(r.one("ap_ack"), ["3", "255", "190"]);
    // …and not to the other station.
    assert_eq!(r.one("b_acks_from_ap"), ["0"]);
    // Our component: UNSUPPORTED (3) for USER_1, ACCEPTED (0) for REQUEST_MESSAGE and the reset.
    let ours: Vec<(String, String)> = r.facts["our_ack"]
        .iter()
        .map(|v| (v[0].clone(), v[1].clone()))
        .collect();
    assert_eq!(
        ours,
        [
            ("31010".to_string(), "3".to_string()),
            ("512".to_string(), "0".to_string()),
            ("246".to_string(), "0".to_string())
        ]
    );
    assert!(r.log.contains("estimator reset by command from 255/190"));
    // The whole parameter list: every index once, names as `mavins config --params` lists them.
    let table = param_table();
    let count: usize = r.one("param_count")[0].parse().expect("count");
    assert_eq!(count, table.len());
    assert_eq!(
        r.one("param_indices"),
        [
            count.to_string(),
            count.to_string(),
            "0".to_string(),
            (count - 1).to_string()
        ]
    );
    for p in &r.facts["param"] {
        let i: usize = p[0].parse().expect("index");
        assert!(
            table[i].starts_with(&format!("| `{}` |", p[1])),
            "index {i}: {} vs {}",
            p[1],
            table[i]
        );
    }
    // PARAM_SET without --allow-param-set: the current value back, and a STATUSTEXT.
    assert_eq!(r.one("set_answer"), ["1.0"]);
    assert_eq!(r.one("refused_text"), ["1"]);
    // Nothing twice, no station's traffic at the other, the impostor never relayed.
    assert_eq!(r.one("dups"), ["0", "0"]);
    assert_eq!(r.one("a_saw_254"), ["0", "b_saw_255", "0"]);
    assert!(!r.facts.contains_key("impostor_relayed"), "{:?}", r.facts);
    // The counters: the autopilot's frames forwarded in and out to both stations; the
    // impostor's frames dropped on link 2.
    for l in r
        .summary
        .lines()
        .filter(|l| l.starts_with("routing on") || l.starts_with("our component"))
    {
        println!("{l}");
    }
    let [ap_in, ..] = routing_line(&r.summary, 0);
    let [g1_in, g1_out, ..] = routing_line(&r.summary, 1);
    let [_, g2_out, g2_dropped, _] = routing_line(&r.summary, 2);
    assert!(ap_in > 300, "{}", r.summary);
    assert!(g1_out > 300 && g2_out > 300, "{}", r.summary);
    assert!(g1_in >= 2, "{}", r.summary);
    // The flood: at most a second's burst plus the rate (500/s over ≈ 1.5 s) forwarded, the rest
    // dropped, and the autopilot's ≈ 340 frames/s still reach the first station.
    assert!(g2_dropped >= 5000 - 2000, "{}", r.summary);
    let after: u64 = r.one("ap_frames_after_flood")[0].parse().expect("count");
    assert!(
        after > 200,
        "{after} autopilot frames in 1.5 s after the flood"
    );
    assert!(
        r.log.contains("routed "),
        "status line without routing figures"
    );
}

#[test]
fn param_set_applies_live_settings_with_the_flag() {
    let r = run("set", &["--allow-param-set"]);
    assert_eq!(r.one("autopilot_seen"), ["1"], "log:\n{}", r.log);
    assert_eq!(r.one("read_answer"), ["1.0"]);
    assert_eq!(r.one("set_answer"), ["4.0"]);
    // A filter setting is not live: refused, the value in force comes back.
    let gyro = mavins::config::Config::default().filter.gyro_noise_rps as f32;
    let answered: f32 = r.one("filter_answer")[0].parse().expect("number");
    assert_eq!(answered, gyro);
    // The new heartbeat rate is in force: ~4 Hz instead of 1 Hz.
    let hz: f64 = r.one("hb97_per_s")[0].parse().expect("rate");
    assert!((3.0..=5.0).contains(&hz), "{hz} heartbeats/s");
}

#[test]
fn documented_parameter_table_is_the_code_s() {
    let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/daemon.md"))
        .expect("docs/daemon.md");
    for row in param_table() {
        assert!(docs.contains(&row), "docs/daemon.md lacks {row}");
    }
}

/// One ground station (255/190 on the first `--gcs`; the second port is unused) with two
/// simulated vehicles behind the autopilot link. Prints `key value` facts.
const FLEET_GCS: &str = r#"
import sys, time
from pymavlink import mavutil
a = mavutil.mavlink_connection(f"udpout:127.0.0.1:{int(sys.argv[1])}", source_system=255, source_component=190)
M = mavutil.mavlink
hb, acks, params, count, t_hb = {}, [], {}, [None], [0.0]
def pump(seconds):
    end = time.time() + seconds
    while time.time() < end:
        if time.time() - t_hb[0] > 0.5:
            t_hb[0] = time.time()
            a.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        m = a.recv_match(blocking=False)
        if m is None:
            time.sleep(0.002)
            continue
        t, src = m.get_type(), (m.get_srcSystem(), m.get_srcComponent())
        if t == "HEARTBEAT":
            hb[src] = hb.get(src, 0) + 1
        elif t == "COMMAND_ACK":
            acks.append((src, m.command, m.result, m.target_system, m.target_component))
        elif t == "PARAM_VALUE":
            params.setdefault(src, set()).add(m.param_index)
            count[0] = m.param_count
def wait_for(cond, seconds):
    end = time.time() + seconds
    while time.time() < end and not cond():
        pump(0.05)
    return cond()
def acked(src, cmd):
    return [x for x in acks if x[0] == src and x[1] == cmd]
ok = wait_for(lambda: all(hb.get((s, c), 0) > 0 for s in (1, 2) for c in (1, 97)), 40)
print("seen", int(ok), hb.get((1, 1), 0), hb.get((2, 1), 0), hb.get((1, 97), 0), hb.get((2, 97), 0))
a.mav.command_long_send(2, 1, M.MAV_CMD_USER_1, 0, 0, 0, 0, 0, 0, 0, 0)
wait_for(lambda: acked((2, 1), M.MAV_CMD_USER_1), 5)
a.mav.command_long_send(2, 97, M.MAV_CMD_REQUEST_MESSAGE, 0, 0, 0, 0, 0, 0, 0, 0)
a.mav.command_long_send(2, 97, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0)
wait_for(lambda: acked((2, 97), M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN), 5)
a.mav.param_request_list_send(2, 97)
wait_for(lambda: count[0] is not None and len(params.get((2, 97), ())) >= count[0], 20)
pump(0.5)
for src in ((1, 1), (2, 1), (1, 97), (2, 97)):
    for x in acks:
        if x[0] == src and x[1] in (M.MAV_CMD_USER_1, M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN):
            print("ack", src[0], src[1], x[1], x[2], x[3], x[4])
print("params", len(params.get((2, 97), ())), len(params.get((1, 97), ())), count[0])
print("done")
"#;

#[test]
fn two_vehicles_routed_and_our_component_answers_as_each() {
    let r = run_with(FLEET_GCS, "fleet", &[], &["--vehicles", "2"]);
    // Both autopilots' HEARTBEATs routed to the station, and ours as both vehicles.
    let seen = r.one("seen");
    assert_eq!(seen[0], "1", "{seen:?}\nlog:\n{}", r.log);
    // (src system, src component, command, result, target system, target component)
    let acks: Vec<Vec<u32>> = r.facts["ack"]
        .iter()
        .map(|v| v.iter().filter_map(|x| x.parse().ok()).collect())
        .collect();
    // The simulator's vehicle 2 answers USER_1 (31010) UNSUPPORTED (3) to 255/190, once;
    // vehicle 1 never saw it. Our 2/97 accepts (0) REQUEST_MESSAGE (512) and the reset (246);
    // our 1/97 answers nothing.
    assert_eq!(
        acks,
        [
            vec![2, 1, 31010, 3, 255, 190],
            vec![2, 97, 512, 0, 255, 190],
            vec![2, 97, 246, 0, 255, 190]
        ],
        "log:\n{}",
        r.log
    );
    // The whole table from 2/97, nothing from 1/97 (not asked).
    let n = param_table().len().to_string();
    assert_eq!(r.one("params"), [n.clone(), "0".to_string(), n]);
    // Only vehicle 2's estimator was reset.
    let resets: Vec<&str> = r
        .log
        .lines()
        .filter(|l| l.contains("estimator reset by command from 255/190"))
        .collect();
    assert_eq!(resets.len(), 1, "{resets:?}");
    // The log's `vehicle=2` field, between colour codes.
    let mut parts = resets[0].split('\x1b');
    let head = parts.next().unwrap_or("").to_string();
    let plain = parts.fold(head, |acc, p| acc + p.split_once('m').map_or(p, |(_, r)| r));
    assert!(plain.ends_with("vehicle=2"), "{plain}");
    let [ap_in, ..] = routing_line(&r.summary, 0);
    let [_, g1_out, ..] = routing_line(&r.summary, 1);
    assert!(ap_in > 600 && g1_out > 600, "{}", r.summary);
}
