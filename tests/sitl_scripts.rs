//! The run-beside scripts (sitl/scripts/*.sh) against a stand-in autopilot: the built-in
//! simulator `mavins-sitl` behind the ports the real autopilot would use. Each script is pointed
//! at a small wrapper (written here into a temp dir) through its override variable
//! (`ARDUCOPTER_BIN`, `SIM_VEHICLE`, `PX4_BIN`, `MAVINS_SITL`). A wrapper behaves like the real
//! program where the scripts used to fail: the arducopter stand-in waits forever for a TCP
//! connection unless SERIAL0 is given without `:wait`; the sim_vehicle.py stand-in starts its
//! "arducopter" in a session of its own (so only a walk of the process tree finds it) and exits
//! at once, like MAVProxy, when `--non-interactive` is missing; the px4 stand-in needs airframe
//! 10040 and the PX4_PARAM_* overrides. Each test checks that the script's `mavins run` streamed
//! estimates (ODOMETRY frames on the ground-station port, and the "N estimates" of its summary),
//! then sends SIGTERM (SIGINT for one) to the script and checks that every process below it, and
//! every process group they led, is gone.
//! Only 127.0.0.1, ports picked free at runtime, every wait bounded.

use std::collections::{HashMap, HashSet};
use std::net::UdpSocket;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[path = "support/sitl_bin.rs"]
mod sitl_bin;
use sitl_bin::{free_udp_port, mavins, mavins_sitl};

const SCRIPTS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/sitl/scripts");
/// ODOMETRY (common.xml id 331): one of the estimate messages `mavins run` streams.
const ODOMETRY: u32 = 331;
/// ODOMETRY frames wanted on the ground-station port before the script is stopped (~2 s of
/// estimates at the daemon's output rate in the sim test, ~30 Hz at speed-up 1).
const WANT_ODOMETRY: usize = 40;

fn temp_dir(tag: &str) -> PathBuf {
    sitl_bin::temp_dir("sitl-scripts", tag)
}

fn write_exe(path: &Path, text: &str) {
    std::fs::write(path, text).expect("write wrapper");
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).expect("chmod wrapper");
}

/// `mavins-sitl` streaming the box flight in real time to HOST:PORT (the wrapper's "$1").
fn sitl_line(sitl: &Path) -> String {
    format!(
        "\"{}\" --udpout \"$1\" --scenario box --duration 120 --speedup 1",
        sitl.display()
    )
}

/// Stand-in for arducopter: SERIAL1 `udpclient:HOST:PORT` is where it streams; like arducopter it
/// waits for a TCP connection on SERIAL0 (tcp:0:wait is SITL's default) unless told otherwise.
fn fake_arducopter(dir: &Path, sitl: &Path) -> PathBuf {
    let path = dir.join("arducopter");
    let text = format!(
        r#"#!/usr/bin/env bash
serial0="tcp:0:wait"; serial1=""
while (($#)); do
    case "$1" in
        --serial0|-A) serial0="$2"; shift ;;
        --serial1|-C) serial1="$2"; shift ;;
    esac
    shift
done
case "$serial0" in *wait*) echo "Waiting for connection ...."; exec sleep 30 ;; esac
[[ "$serial1" == udpclient:* ]] || {{ echo "no --serial1 udpclient:HOST:PORT" >&2; exit 1; }}
set -- "${{serial1#udpclient:}}"
exec {}
"#,
        sitl_line(sitl)
    );
    write_exe(&path, &text);
    path
}

/// Stand-in for sim_vehicle.py: "arducopter" in a new session, MAVProxy's `--out udp:HOST:PORT`
/// as the destination; without `--non-interactive` MAVProxy exits at once and so does this.
fn fake_sim_vehicle(dir: &Path, sitl: &Path) -> PathBuf {
    let path = dir.join("sim_vehicle.py");
    let text = format!(
        r#"#!/usr/bin/env bash
out=""; mp=""
while (($#)); do
    case "$1" in
        --out) out="$2"; shift ;;
        --out=*) out="${{1#--out=}}" ;;
        --mavproxy-args) mp="$2"; shift ;;
        --mavproxy-args=*) mp="${{1#--mavproxy-args=}}" ;;
    esac
    shift
done
[[ "$out" == udp:* ]] || {{ echo "no --out udp:HOST:PORT" >&2; exit 1; }}
set -- "${{out#udp:}}"
setsid {} &
case " $mp " in *" --non-interactive "*) ;; *) echo "MAVProxy exited"; exit 0 ;; esac
wait
"#,
        sitl_line(sitl)
    );
    write_exe(&path, &text);
    path
}

/// Stand-in for PX4 SITL: the offboard link of instance 0 sends to 14540 (here MAVINS_PORT, the
/// port the script gave mavins); needs the SIH quad airframe and the IMU-rate overrides.
fn fake_px4(dir: &Path, sitl: &Path) -> PathBuf {
    let path = dir.join("px4");
    let text = format!(
        r#"#!/usr/bin/env bash
[[ "${{PX4_SYS_AUTOSTART:-}}" == 10040 ]] || {{ echo "airframe ${{PX4_SYS_AUTOSTART:-}}" >&2; exit 1; }}
[[ "${{PX4_PARAM_IMU_INTEG_RATE:-}}" == 400 ]] || {{ echo "no IMU_INTEG_RATE override" >&2; exit 1; }}
set -- "127.0.0.1:$MAVINS_PORT"
exec {}
"#,
        sitl_line(sitl)
    );
    write_exe(&path, &text);
    path
}

/// A stand-in that fails to start.
fn fake_broken(dir: &Path) -> PathBuf {
    let path = dir.join("broken");
    write_exe(
        &path,
        "#!/usr/bin/env bash\necho 'cannot start' >&2\nexit 3\n",
    );
    path
}

/// (parent pid, process group, state) of every process, from /proc/*/stat.
fn processes() -> HashMap<u32, (u32, u32, char)> {
    let mut out = HashMap::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for entry in dir.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        if let Some(info) = stat(pid) {
            out.insert(pid, info);
        }
    }
    out
}

/// proc(5): "pid (comm) state ppid pgrp ...", comm may hold spaces and parentheses.
fn stat(pid: u32) -> Option<(u32, u32, char)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &text[text.rfind(')')? + 1..];
    let mut f = rest.split_whitespace();
    let state = f.next()?.chars().next()?;
    let ppid = f.next()?.parse().ok()?;
    let pgrp = f.next()?.parse().ok()?;
    Some((ppid, pgrp, state))
}

fn comm(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm"))
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// Every process below `root` (by parent pid).
fn tree(root: u32) -> Vec<u32> {
    let all = processes();
    let mut out = Vec::new();
    let mut todo = vec![root];
    while let Some(p) = todo.pop() {
        for (&c, &(ppid, _, _)) in &all {
            if ppid == p {
                out.push(c);
                todo.push(c);
            }
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    stat(pid).is_some_and(|(_, _, state)| state != 'Z' && state != 'X')
}

/// The script under test, its output files and the ground-station socket.
struct Run {
    child: Child,
    dir: PathBuf,
    gcs: UdpSocket,
}

impl Drop for Run {
    fn drop(&mut self) {
        // A failed assertion must not leave the session running.
        let pids = tree(self.child.id());
        let _ = self.child.kill();
        let _ = self.child.wait();
        for p in pids {
            let _ = Command::new("kill")
                .args(["-KILL", &p.to_string()])
                .status();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn start(tag: &str, script: &str, args: &[&str], env: &[(&str, String)]) -> Run {
    let dir = temp_dir(tag);
    let gcs = UdpSocket::bind("127.0.0.1:0").expect("ground-station socket");
    gcs.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("read timeout");
    let gcs_port = gcs.local_addr().expect("gcs address").port();
    let mut cmd = Command::new("bash");
    cmd.arg(Path::new(SCRIPTS).join(script))
        .args(args)
        .env("MAVINS", mavins())
        .env("MAVINS_PORT", free_udp_port().to_string())
        .env("MAVINS_GCS", format!("udpout:127.0.0.1:{gcs_port}"))
        .env("PATH", std::env::var("PATH").unwrap_or_default())
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(dir.join("stdout")).expect("stdout file"))
        .stderr(std::fs::File::create(dir.join("stderr")).expect("stderr file"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    let child = cmd.spawn().expect("start the script");
    Run { child, dir, gcs }
}

impl Run {
    fn output(&self) -> String {
        let read = |n: &str| std::fs::read_to_string(self.dir.join(n)).unwrap_or_default();
        format!(
            "--- stdout\n{}\n--- stderr\n{}",
            read("stdout"),
            read("stderr")
        )
    }

    /// ODOMETRY frames on the ground-station port until `want` arrived (or the script ended, or
    /// 30 s passed).
    fn odometry(&mut self, want: usize) -> usize {
        let t0 = Instant::now();
        let mut buf = [0u8; 2048];
        let mut n = 0;
        while n < want && t0.elapsed() < Duration::from_secs(30) {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            if let Ok(len) = self.gcs.recv(&mut buf) {
                n += frames(&buf[..len])
                    .into_iter()
                    .filter(|&id| id == ODOMETRY)
                    .count();
            }
        }
        n
    }

    /// Exit status of the script within `limit`, or None.
    fn wait_exit(&mut self, limit: Duration) -> Option<i32> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status.code().unwrap_or(-1));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }
}

/// Message ids of the MAVLink 1/2 frames in one datagram (mavlink.io serialization: v1 0xFE,
/// id at byte 5; v2 0xFD, 24-bit id at bytes 7..10, signature of 13 bytes when flag 0x01).
fn frames(mut d: &[u8]) -> Vec<u32> {
    let mut ids = Vec::new();
    while d.len() >= 8 {
        let len = d[1] as usize;
        let (id, total) = match d[0] {
            0xFE => (u32::from(d[5]), 6 + len + 2),
            0xFD if d.len() >= 10 => {
                let sig = if d[2] & 1 != 0 { 13 } else { 0 };
                (
                    u32::from_le_bytes([d[7], d[8], d[9], 0]),
                    10 + len + 2 + sig,
                )
            }
            _ => break,
        };
        if total > d.len() {
            break;
        }
        ids.push(id);
        d = &d[total..];
    }
    ids
}

/// "…; N estimates" of the `mavins run` summary.
fn estimates(stdout: &str) -> Option<u64> {
    let line = stdout.lines().find(|l| l.starts_with("estimator:"))?;
    let before = line.strip_suffix(" estimates")?;
    before.rsplit(' ').next()?.parse().ok()
}

/// The script runs mavins beside its autopilot stand-in: estimates reach the ground station,
/// `signal` (TERM or INT) stops the script within 10 s with status 0, mavins prints its summary,
/// and no process of the session (by pid, and by process group) is left.
fn check_session(mut run: Run, signal: &str) {
    let n = run.odometry(WANT_ODOMETRY);
    assert!(
        n >= WANT_ODOMETRY,
        "only {n} ODOMETRY frames from mavins\n{}",
        run.output()
    );
    assert!(
        run.child.try_wait().ok().flatten().is_none(),
        "the script ended by itself\n{}",
        run.output()
    );
    let own_pgrp = stat(std::process::id()).map(|(_, g, _)| g);
    let pids = tree(run.child.id());
    let names: Vec<String> = pids.iter().map(|&p| comm(p)).collect();
    assert!(
        names.iter().any(|c| c == "mavins") && names.iter().any(|c| c == "mavins-sitl"),
        "mavins and mavins-sitl should run below the script: {names:?}"
    );
    let groups: HashSet<u32> = pids
        .iter()
        .filter_map(|&p| stat(p).map(|(_, g, _)| g))
        .filter(|&g| Some(g) != own_pgrp)
        .collect();
    let killed = Command::new("kill")
        .args([&format!("-{signal}"), &run.child.id().to_string()])
        .status();
    assert!(killed.is_ok_and(|s| s.success()), "cannot send SIG{signal}");
    let code = run.wait_exit(Duration::from_secs(10));
    assert_eq!(code, Some(0), "exit after SIG{signal}\n{}", run.output());
    let left: Vec<(u32, String)> = pids
        .iter()
        .filter(|&&p| alive(p))
        .map(|&p| (p, comm(p)))
        .collect();
    assert!(left.is_empty(), "left running: {left:?}\n{}", run.output());
    let in_groups: Vec<u32> = processes()
        .into_iter()
        .filter(|(_, (_, g, s))| groups.contains(g) && *s != 'Z')
        .map(|(p, _)| p)
        .collect();
    assert!(
        in_groups.is_empty(),
        "left in the session's process groups: {in_groups:?}"
    );
    let out = run.output();
    let est = estimates(&out);
    assert!(
        est.is_some_and(|e| e > 0),
        "no estimates in mavins' summary\n{out}"
    );
}

#[test]
fn ardupilot_bare_binary() {
    let dir = temp_dir("ap-bin-wrappers");
    let bin = fake_arducopter(&dir, &mavins_sitl());
    let run = start(
        "ap-bin",
        "ardupilot-sitl.sh",
        &[],
        &[
            ("ARDUCOPTER_BIN", bin.display().to_string()),
            ("ARDUPILOT_WORKDIR", dir.join("work").display().to_string()),
        ],
    );
    check_session(run, "TERM");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ardupilot_sim_vehicle() {
    let dir = temp_dir("ap-sv-wrappers");
    let sv = fake_sim_vehicle(&dir, &mavins_sitl());
    let run = start(
        "ap-sv",
        "ardupilot-sitl.sh",
        &["--noisy"],
        &[("SIM_VEHICLE", sv.display().to_string())],
    );
    check_session(run, "TERM");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn px4_sih() {
    let dir = temp_dir("px4-wrappers");
    let px4 = fake_px4(&dir, &mavins_sitl());
    let run = start(
        "px4",
        "px4-sitl.sh",
        &[],
        &[
            ("PX4_BIN", px4.display().to_string()),
            ("PX4_DIR", dir.display().to_string()),
            // The parameter check's pymavlink process is part of the session when SIGTERM comes.
            ("PX4_PARAM_CHECK_DELAY", "0".to_string()),
        ],
    );
    check_session(run, "TERM");
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGINT, what Ctrl-C sends, stops the session the same way.
#[test]
fn builtin_sim() {
    let run = start(
        "builtin",
        "builtin-sim.sh",
        &["--scenario", "box", "--duration", "120"],
        &[("MAVINS_SITL", mavins_sitl().display().to_string())],
    );
    check_session(run, "INT");
}

/// The built-in session ends with the simulated flight: status 0 and mavins' summary.
#[test]
fn builtin_sim_ends_with_the_flight() {
    let mut run = start(
        "builtin-end",
        "builtin-sim.sh",
        &["--scenario", "box", "--duration", "3", "--speedup", "2"],
        &[("MAVINS_SITL", mavins_sitl().display().to_string())],
    );
    let code = run.wait_exit(Duration::from_secs(20));
    assert_eq!(code, Some(0), "exit status\n{}", run.output());
    let est = estimates(&run.output());
    assert!(est.is_some_and(|e| e > 0), "no estimates\n{}", run.output());
}

/// An autopilot that does not start: the script says so, exits non-zero, and stops mavins.
#[test]
fn failed_autopilot_is_an_error() {
    let dir = temp_dir("broken-wrappers");
    let broken = fake_broken(&dir);
    let mut run = start(
        "broken",
        "ardupilot-sitl.sh",
        &[],
        &[
            ("ARDUCOPTER_BIN", broken.display().to_string()),
            ("ARDUPILOT_WORKDIR", dir.join("work").display().to_string()),
        ],
    );
    std::thread::sleep(Duration::from_millis(1000));
    let pids = tree(run.child.id());
    assert!(
        pids.iter().any(|&p| comm(p) == "mavins"),
        "mavins should run below the script"
    );
    let code = run.wait_exit(Duration::from_secs(15));
    assert_eq!(code, Some(1), "exit status\n{}", run.output());
    let left: Vec<u32> = pids.into_iter().filter(|&p| alive(p)).collect();
    assert!(left.is_empty(), "left running: {left:?}\n{}", run.output());
    assert!(
        run.output().contains("failed to start"),
        "no message\n{}",
        run.output()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
