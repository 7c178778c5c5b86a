//! The report page (`--report DIR`) in a real browser, and its numbers against the text report.
//!
//! Headless Chromium loads `DIR/index.html` from disk with networking off; the page's own inline
//! script checks that every figure drew data and records any script error in the DOM, which
//! `--dump-dom` hands back. Chromium's console output (stderr) must hold no error either.
//! Without Chromium the browser tests are skipped locally, and fail when `CI=true`
//! (`.ci/run` installs the Debian package `chromium`).
//!
//! The page is written from whatever the replay's pipeline emits, so the same checks hold for
//! any input format: add a log to `REPLAYS` to cover it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Logs replayed with `--report` (tests/data).
const REPLAYS: &[&str] = &["box.tlog", "gpsglitch.tlog"];

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mavins-report-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// `mavins ARGS`; (stdout, stderr), failing on a non-zero exit.
fn mavins(args: &[&str]) -> (String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(args)
        .env_remove("RUST_LOG")
        .output()
        .expect("mavins runs");
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "mavins {args:?} failed:\n{se}");
    (so, se)
}

/// The browser, or `None` (skip) outside CI.
fn chromium() -> Option<PathBuf> {
    let found = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists());
    if found.is_none() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI=true but chromium is not installed (.ci/run installs it)"
        );
        eprintln!("chromium not installed: browser check skipped (CI=true makes this fail)");
    }
    found
}

/// One browser at a time: two at once on a 2-core machine starve each other.
static BROWSER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Load the page in headless Chromium; (dumped DOM, Chromium's stderr). Bounded to 90 s.
fn load(browser: &Path, page: &Path) -> (String, String) {
    let _one = BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let profile = temp_dir(&format!(
        "profile-{}",
        page.parent()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    ));
    let dom_path = profile.join("dom.html");
    let err_path = profile.join("stderr.txt");
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .stdout(std::fs::File::create(&dom_path).expect("dom file"))
        .stderr(std::fs::File::create(&err_path).expect("stderr file"))
        .stdin(Stdio::null())
        .spawn()
        .expect("chromium starts");
    let deadline = Instant::now() + Duration::from_secs(90);
    loop {
        match child.try_wait().expect("wait") {
            Some(status) => {
                assert!(status.success(), "chromium exited with {status}");
                break;
            }
            None if Instant::now() > deadline => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("chromium did not finish loading {} in 90 s", page.display());
            }
            None => std::thread::sleep(Duration::from_millis(100)),
        }
    }
    let dom = std::fs::read_to_string(&dom_path).expect("dom");
    let err = std::fs::read_to_string(&err_path).unwrap_or_default();
    let _ = std::fs::remove_dir_all(&profile);
    (dom, err)
}

/// The page loads without console or script errors, needs nothing from the network, and every
/// figure drew data; at least `min_plots` figures.
fn check_in_browser(page: &Path, min_plots: usize) {
    let html = std::fs::read_to_string(page).expect("page written");
    // Self-contained: nothing to fetch (the SVG namespace URI is a name, not a fetch).
    for bad in [
        "<link",
        "src=\"http",
        "href=\"http",
        "<img",
        "@import",
        "url(http",
    ] {
        assert!(!html.contains(bad), "{}: references {bad}", page.display());
    }
    let Some(browser) = chromium() else { return };
    let (dom, stderr) = load(&browser, page);
    let console: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .collect();
    assert!(console.is_empty(), "console output: {console:#?}");
    let errors = dom
        .split("<pre id=\"page-errors\">")
        .nth(1)
        .and_then(|r| r.split("</pre>").next())
        .unwrap_or_else(|| {
            panic!(
                "no error box in the DOM of {} ({} bytes); chromium said:\n{stderr}",
                page.display(),
                dom.len()
            )
        });
    assert!(errors.trim().is_empty(), "script errors: {errors}");
    let check = dom
        .split("data-selfcheck=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .expect("the self-check ran (no data-selfcheck attribute: script did not run)");
    let n: usize = check
        .strip_prefix("ok ")
        .and_then(|r| r.strip_suffix(" plots"))
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("self-check: {check}"));
    let figures = html.matches("<figure class=\"plot\"").count();
    assert_eq!(n, figures, "the browser saw {n} of {figures} figures");
    assert!(n >= min_plots, "{n} plots, expected at least {min_plots}");
}

/// Cells of the HTML table row `<tr data-row="NAME">…</tr>`.
fn html_row(html: &str, name: &str) -> Vec<String> {
    let start = format!("<tr data-row=\"{name}\">");
    let row = html
        .split(&start)
        .nth(1)
        .and_then(|r| r.split("</tr>").next())
        .unwrap_or_else(|| panic!("no row {name} in the page"));
    row.split("<td>")
        .skip(1)
        .map(|c| c.split("</td>").next().unwrap_or("").to_string())
        .collect()
}

/// Fields after `prefix` on the text line that starts with it.
fn text_row(text: &str, prefix: &str) -> Vec<String> {
    let line = text
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line '{prefix}' in:\n{text}"));
    line[prefix.len()..]
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

/// The numbers in "name 1.0 %, name 2.5 %, …" on the text line starting with `prefix`.
fn text_numbers(text: &str, prefix: &str) -> Vec<f64> {
    let line = text
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line '{prefix}'"));
    line[prefix.len()..]
        .split(|c: char| c.is_whitespace() || c == ',' || c == ';' || c == ':')
        .filter_map(|w| w.parse::<f64>().ok())
        .collect()
}

/// Every number of the page's tables equals the text report's.
fn check_numbers(html: &str, text: &str) {
    for name in [
        "mavins airborne",
        "autopilot airborne",
        "mavins whole log",
        "autopilot whole log",
    ] {
        let (page, txt) = (html_row(html, name), text_row(text, name));
        assert_eq!(page.len(), 7, "{name}: {page:?}");
        assert_eq!(page, txt, "{name}: page vs text");
    }
    let pct = |row: &str| -> Vec<f64> {
        html_row(html, row)
            .iter()
            .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    };
    let within = text_numbers(text, "truth within mavins 3-sigma (airborne):");
    assert_eq!(pct("within 3-sigma %"), within[..3].to_vec());
    let nees = text_numbers(text, "mean NEES (3 dof, chi-square mean 3):");
    // "… chi2(3) 97.5 % point: a, b, c": the three means, then 97.5, then the three fractions.
    assert_eq!(pct("mean NEES"), nees[..3].to_vec());
    assert_eq!(pct("NEES below 97.5 %"), nees[4..7].to_vec());
    for source in ["gps_pos", "gps_vel", "baro", "mag"] {
        let f = text_row(text, &format!("  {source} "));
        let counts: Vec<String> = f
            .iter()
            .filter(|w| w.parse::<u64>().is_ok())
            .cloned()
            .collect();
        assert_eq!(html_row(html, source), counts, "{source} fused/rejected");
    }
}

/// `mavins replay NAME --report DIR` (DIR unique per `test`); (page, stdout).
fn replay_with_report(name: &str, test: &str) -> (PathBuf, String) {
    let dir = temp_dir(&format!("{test}-{name}"));
    let (stdout, _) = mavins(&[
        "replay",
        &data(name).to_string_lossy(),
        "--report",
        &dir.to_string_lossy(),
    ]);
    let page = dir.join("index.html");
    assert!(
        stdout.contains(&format!("report: {}", page.display())),
        "{stdout}"
    );
    (page, stdout)
}

#[test]
fn replay_pages_load_in_a_browser_with_every_plot_drawn() {
    for name in REPLAYS {
        let (page, _) = replay_with_report(name, "browser");
        // Track, 9 error axes, NEES, events and one test-ratio plot per aiding source (4 here).
        check_in_browser(&page, 16);
        let html = std::fs::read_to_string(&page).expect("page");
        assert!(html.contains("gps_pos test ratio") && html.contains("NEES (3 dof)"));
        let _ = std::fs::remove_dir_all(page.parent().expect("dir"));
    }
}

#[test]
fn replay_page_numbers_equal_the_text_report() {
    for name in REPLAYS {
        let (page, stdout) = replay_with_report(name, "numbers");
        let html = std::fs::read_to_string(&page).expect("page");
        check_numbers(&html, &stdout);
        let _ = std::fs::remove_dir_all(page.parent().expect("dir"));
    }
    // The glitch log's page lists the rejections the text report counts.
    let (page, stdout) = replay_with_report("gpsglitch.tlog", "glitch");
    let html = std::fs::read_to_string(&page).expect("page");
    let rejected = html_row(&html, "gps_pos")[1].parse::<u64>().expect("count");
    assert!(rejected > 0, "{stdout}");
    assert!(
        html.contains("class=\"warn\""),
        "no warning event on the page"
    );
}

#[test]
fn sim_page_loads_in_a_browser_with_the_terminal_s_numbers() {
    let dir = temp_dir("sim");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port();
    let (stdout, stderr) = mavins(&[
        "sim",
        "--duration",
        "40",
        "--speedup",
        "40",
        "--gcs",
        &format!("udpout:127.0.0.1:{port}"),
        "--report",
        &dir.to_string_lossy(),
    ]);
    // The first screen: the table, the alignment event, the summary and the page; no INFO logs.
    assert!(stdout.contains("event: aligned"), "{stdout}");
    assert!(stdout.contains("RMSE against truth"), "{stdout}");
    assert!(
        !stderr.contains("INFO"),
        "INFO logs on the first screen:\n{stderr}"
    );
    assert!(!stdout.contains("simulator ready"), "{stdout}");
    let page = dir.join("index.html");
    assert!(
        stdout.lines().last() == Some(format!("report: {}", page.display()).as_str()),
        "{stdout}"
    );
    check_in_browser(&page, 16);
    // The page's tables are the terminal's (both against the vehicle's exact truth).
    let html = std::fs::read_to_string(&page).expect("page");
    for (page_row, text_prefix) in [
        ("mavins airborne", "airborne "),
        ("mavins whole log", "whole flight "),
    ] {
        assert_eq!(
            html_row(&html, page_row),
            text_row(&stdout, text_prefix),
            "{page_row}"
        );
    }
    let number_row = |row: &str| -> Vec<f64> {
        html_row(&html, row)
            .iter()
            .map(|c| c.parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    };
    let within = text_numbers(&stdout, "truth within 3σ (airborne):");
    assert_eq!(number_row("within 3-sigma %"), within);
    let nees = text_numbers(&stdout, "mean NEES (χ²₃ mean 3):");
    assert_eq!(number_row("mean NEES"), nees);
    // The recording the plots come from replays.
    let (text, _) = mavins(&["replay", &dir.join("flight.tlog").to_string_lossy()]);
    assert!(text.contains("RMSE against truth"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sim_help_offers_only_its_own_options() {
    let (help, _) = mavins(&["sim", "--help"]);
    assert!(help.contains("--report <DIR>"), "{help}");
    for other in ["--udpout", "--bind"] {
        assert!(!help.contains(other), "sim --help lists {other}:\n{help}");
    }
}
