//! The HTML replay in a real browser: headless Chromium opens the maze1 replay at two slider
//! positions, takes a screenshot of each, and the test checks that the robots moved between
//! them (in the page's own record of what it drew, and in the pictures) and that the page
//! raised no script error.
//!
//! No WebDriver is needed: the replay opens at the time its URL fragment names
//! (`replay.html#t=6`) and writes what it drew and any caught error into the DOM, which
//! `chromium --dump-dom` prints. Every browser runs in its own process group with a fresh
//! profile directory; the group is killed by its id when the run ends, also on failure.
//!
//! Chromium is required, not optional: CI installs it (Debian's `chromium` package), and a
//! machine without it fails this test with a line saying so.

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod deadline;

const FLEET: &str = env!("CARGO_BIN_EXE_fleet");
const CHROMIUM_TIMEOUT: Duration = Duration::from_secs(90);

/// The flags BROWSER-NOTES.md asks for: headless as root, and no background traffic to a
/// network this machine does not have.
const CHROMIUM_FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--hide-scrollbars",
    "--window-size=1000,800",
    // Enough virtual time for the page's script to run; the page starts paused at the
    // fragment's time, so nothing animates meanwhile.
    "--virtual-time-budget=3000",
];

fn chromium() -> PathBuf {
    let path = std::env::var_os("FLEET_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        path.exists(),
        "chromium not found at {}: install it with `apt-get install -y chromium chromium-driver` \
         (or point FLEET_CHROMIUM at it); this test does not skip",
        path.display()
    );
    path
}

/// A directory of this test run's own, removed at the end.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!("fleet-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create a temp dir");
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A browser process group; dropping it kills the whole group (the browser and the
/// renderer, GPU and zygote processes it forked) by the group's id.
struct Browser {
    child: Child,
}

impl Browser {
    fn kill_group(&mut self) {
        let group = format!("-{}", self.child.id());
        let _ = Command::new("kill")
            .args(["-KILL", "--", &group])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
        let _ = self.child.wait();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        self.kill_group();
    }
}

/// Runs chromium with `extra` flags on `url` and returns its standard output.
fn run_chromium(profile: &Path, extra: &[String], url: &str) -> String {
    let mut command = Command::new(chromium());
    command
        .args(CHROMIUM_FLAGS)
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .process_group(0);
    let child = command.spawn().expect("start chromium");
    let mut browser = Browser { child };
    let mut stdout = browser.child.stdout.take().expect("chromium's stdout");
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stdout.read_to_string(&mut text);
        text
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = browser.child.try_wait().expect("poll chromium") {
            break status;
        }
        if started.elapsed() > CHROMIUM_TIMEOUT {
            browser.kill_group();
            panic!("chromium did not finish {url} within {CHROMIUM_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    // Stray children may still hold the pipe; the group kill ends them.
    browser.kill_group();
    let text = reader.join().expect("read chromium's output");
    assert!(status.success(), "chromium failed on {url}: {status}");
    text
}

/// The text of the `<pre id="NAME" ...>...</pre>` element in a DOM dump.
fn pre_text(dom: &str, id: &str) -> String {
    let open = format!("<pre id=\"{id}\"");
    let start = dom
        .find(&open)
        .unwrap_or_else(|| panic!("no #{id} in the page:\n{dom}"));
    let body = &dom[start..];
    let content_start = body.find('>').expect("the element's tag ends") + 1;
    let content_end = body.find("</pre>").expect("the element closes");
    body[content_start..content_end]
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

struct Drawn {
    t: f64,
    /// Per robot x, y in cells (cell centre at + 0.5).
    cells: Vec<[f64; 2]>,
    /// Per robot x, y in canvas pixels.
    drawn_px: Vec<[f64; 2]>,
}

fn open_at(profile: &Path, replay: &Path, t: f64, shot: &Path) -> Drawn {
    let url = format!("file://{}#t={t}", replay.display());
    let dom = run_chromium(profile, &["--dump-dom".to_string()], &url);
    assert!(
        dom.contains("data-ready=\"1\""),
        "the replay script did not finish at t={t}:\n{dom}"
    );
    let errors = pre_text(&dom, "errors");
    assert!(
        errors.trim().is_empty() || errors.trim() == "[]",
        "the replay raised script errors at t={t}: {errors}"
    );
    let state: serde_json::Value =
        serde_json::from_str(&pre_text(&dom, "state")).expect("the state is JSON");
    let points = |key: &str| -> Vec<[f64; 2]> {
        state[key]
            .as_array()
            .unwrap_or_else(|| panic!("state.{key} is a list: {state}"))
            .iter()
            .map(|p| {
                [
                    p[0].as_f64().expect("a number"),
                    p[1].as_f64().expect("a number"),
                ]
            })
            .collect()
    };
    run_chromium(profile, &[format!("--screenshot={}", shot.display())], &url);
    Drawn {
        t: state["t"].as_f64().expect("state.t"),
        cells: points("cells"),
        drawn_px: points("drawn_px"),
    }
}

#[test]
fn maze1_replay_moves_its_robots_between_two_slider_positions() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = TempDir::new("replay");
    let solution = dir.0.join("maze1.json");
    let replay = dir.0.join("replay.html");
    let out = deadline::output(
        Command::new(FLEET)
            .current_dir(root)
            .args(["plan", "configs/maze1.toml", "--out"])
            .arg(&solution),
    );
    assert!(out.status.success(), "fleet plan maze1: {out:?}");
    let out = deadline::output(
        Command::new(FLEET)
            .args(["render"])
            .arg(&solution)
            .arg("--html")
            .arg(&replay),
    );
    assert!(out.status.success(), "fleet render --html: {out:?}");

    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&solution).expect("read the solution"))
            .expect("the solution is JSON");
    let paths = file["paths"].as_array().expect("paths").clone();

    let (t1, t2) = (1.0, 6.0);
    let shot1 = dir.0.join("t1.png");
    let shot2 = dir.0.join("t2.png");
    let profile1 = TempDir::new("chromium-profile");
    let first = open_at(&profile1.0, &replay, t1, &shot1);
    let profile2 = TempDir::new("chromium-profile");
    let second = open_at(&profile2.0, &replay, t2, &shot2);

    assert_eq!(first.t, t1);
    assert_eq!(second.t, t2);
    assert_eq!(first.cells.len(), paths.len());
    assert_eq!(second.cells.len(), paths.len());
    // At whole steps the page draws every robot on the centre of its planned cell.
    for (t, drawn) in [(t1, &first), (t2, &second)] {
        for (robot, path) in paths.iter().enumerate() {
            let path = path.as_array().expect("a path");
            let cell = &path[(t as usize).min(path.len() - 1)];
            let expected = [
                cell[0].as_f64().expect("x") + 0.5,
                cell[1].as_f64().expect("y") + 0.5,
            ];
            let got = drawn.cells[robot];
            assert!(
                (got[0] - expected[0]).abs() < 1e-6 && (got[1] - expected[1]).abs() < 1e-6,
                "robot {} at t={t}: drawn at {got:?}, planned at {expected:?}",
                robot + 1
            );
        }
    }
    let moved = first
        .drawn_px
        .iter()
        .zip(&second.drawn_px)
        .filter(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]) > 5.0)
        .count();
    assert!(
        moved >= 2,
        "the robots should have moved between t={t1} and t={t2}: {:?} vs {:?}",
        first.drawn_px,
        second.drawn_px
    );

    let png1 = std::fs::read(&shot1).expect("the first screenshot exists");
    let png2 = std::fs::read(&shot2).expect("the second screenshot exists");
    for png in [&png1, &png2] {
        assert!(
            png.len() > 1000 && png.starts_with(b"\x89PNG"),
            "a PNG screenshot"
        );
    }
    assert_ne!(
        png1, png2,
        "the two screenshots must differ: the robots moved"
    );
}
