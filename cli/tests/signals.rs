//! Interrupts and output folders as a user meets them (issue 27): Ctrl-C during the
//! reducer's verbs, a second signal (Ctrl-C twice, `timeout`'s SIGTERM to proper and to
//! its process group), two runs into one folder, a full disk on a folder holding an
//! earlier run, and an earlier run's figures.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::common::stderr;

/// tests/systems/two-mass (needs target/fmus/TwoMass.fmu).
fn two_mass() -> Option<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    if !root.join("target/fmus/TwoMass.fmu").is_file() {
        skip_or_fail!("skipping: no target/fmus/TwoMass.fmu (run `cargo xtask fmus`)");
        return None;
    }
    Some(
        root.join("tests/systems/two-mass/system.toml")
            .display()
            .to_string(),
    )
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The names in `dir` (none when it does not exist yet), sorted.
fn entries(dir: &Path) -> Vec<String> {
    let Ok(read) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = read
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Waits until `ready` holds (polling), at most 60 s.
fn wait_for(what: &str, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < Duration::from_secs(60), "never {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A spawned proper that is killed if the test fails before it ends (the runs here
/// would otherwise go on for ever).
struct Running(Option<Child>);

impl Running {
    fn spawn(c: &mut Command) -> Running {
        Running(Some(c.spawn().unwrap()))
    }
    fn id(&self) -> u32 {
        self.0.as_ref().unwrap().id()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Waits for `child` at most `limit`; kills it and fails past that.
fn wait_output(mut running: Running, limit: Duration, what: &str) -> Output {
    let mut child = running.0.take().unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("{what}: still running after {limit:?}: {}", stderr(&o));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn signal(pid: u32, sig: &str) {
    assert!(
        Command::new("kill")
            .args([sig, &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
}

/// Issue 27 item 2: Ctrl-C during `activity`, `reduce`, `tune` and `compare` killed the
/// process at once: the folder said "running" and the FMUs' extraction folders
/// (`proper-fmu-<pid>-*`) stayed in TMPDIR. Each must stop at the next step, mark the
/// folder interrupted, exit 130 and leave TMPDIR empty.
#[test]
fn ctrl_c_stops_the_reducer_verbs_cleanly() {
    let Some(system) = two_mass() else { return };
    // Long enough that the signal comes during the first run (1e8 steps).
    let verbs: [&[&str]; 4] = [
        &["activity", &system, "--stop-time", "1e5"],
        &[
            "reduce",
            &system,
            "--stop-time",
            "1e5",
            "--no-step-search",
            "--timing-rounds",
            "1",
        ],
        &[
            "tune",
            &system,
            "--stop-time",
            "1e5",
            "--timing-rounds",
            "1",
        ],
        &[
            "compare",
            &system,
            "--with",
            &format!("same={system}"),
            "--stop-time",
            "1e5",
            "--timing-rounds",
            "1",
        ],
    ];
    for args in verbs {
        let verb = args[0];
        let d = tempfile::tempdir().unwrap();
        let tmp = d.path().join("tmp");
        std::fs::create_dir(&tmp).unwrap();
        let out = d.path().join("out");
        let child = Running::spawn(
            Command::new(env!("CARGO_BIN_EXE_proper"))
                .args(args)
                .arg("--out")
                .arg(&out)
                .env("TMPDIR", &tmp)
                .stdout(Stdio::null())
                .stderr(Stdio::piped()),
        );
        // Stepping: the FMU is extracted and the folder marked running.
        wait_for(&format!("{verb} started"), || {
            !entries(&tmp).is_empty() && out.join("summary.json").is_file()
        });
        std::thread::sleep(Duration::from_millis(500));
        signal(child.id(), "-INT");
        let o = wait_output(child, Duration::from_secs(30), verb);
        assert_eq!(o.status.code(), Some(130), "{verb}: {}", stderr(&o));
        assert!(stderr(&o).contains("interrupted"), "{verb}: {}", stderr(&o));
        assert_eq!(summary(&out)["status"], "interrupted", "{verb}");
        assert_eq!(
            entries(&tmp),
            Vec::<String>::new(),
            "{verb}: TMPDIR is left empty"
        );
        assert!(
            !out.join(".proper.lock").exists(),
            "{verb}: the folder's lock is released"
        );
    }
}

/// The wide FMU of test-fmus in a folder with a system file that runs until stopped
/// (1e9 s at 1 ms, a row a second), results and bonds streamed.
fn endless_run() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    test_fmus::write_wide(&d.path().join("wide.fmu")).unwrap();
    std::fs::write(
        d.path().join("system.toml"),
        r#"
[experiment]
stop_time = 1e9
step = 1e-3
output_interval = 1.0
[[units]]
name = "A"
fmu = "wide.fmu"
[[units]]
name = "B"
fmu = "wide.fmu"
[[connections]]
from = "A.y"
to = "B.u"
[record]
variables = ["A.t", "B.t"]
"#,
    )
    .unwrap();
    d
}

/// What a second signal must still leave: every file complete and in place (no hidden
/// temporary), the summary "interrupted", results up to its final time.
fn assert_complete_and_interrupted(out: &Path, what: &str) {
    let names = entries(out);
    assert_eq!(
        names,
        ["bonds.csv", "results.csv", "summary.json", "units.csv"],
        "{what}: every file in place, nothing hidden"
    );
    let s = summary(out);
    assert_eq!(s["status"], "interrupted", "{what}: {s}");
    let t = s["final_time_s"].as_f64().unwrap();
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(text.ends_with('\n'), "{what}: whole rows");
    let last: f64 = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        t > 0.0 && (last - t).abs() <= 1e-9 * t,
        "{what}: last row {last}, final {t}"
    );
    let bonds = std::fs::read_to_string(out.join("bonds.csv")).unwrap();
    assert!(bonds.starts_with("time"), "{what}: {bonds}");
}

/// Issue 27 item 15: SIGINT twice 1 ms apart left results.csv renamed but bonds.csv
/// hidden; SIGTERM twice (what `timeout` does) left only hidden temporaries and the
/// summary "running". A second signal must still leave every file complete.
#[test]
fn a_second_signal_still_leaves_every_file_complete() {
    for (sig, gap_ms) in [("-INT", 1), ("-TERM", 1), ("-INT", 20), ("-TERM", 0)] {
        let what = format!("{sig} twice, {gap_ms} ms apart");
        let d = endless_run();
        let out = d.path().join("out");
        let child = Running::spawn(
            Command::new(env!("CARGO_BIN_EXE_proper"))
                .args(["run", "system.toml", "--out", "out"])
                .current_dir(d.path())
                .stderr(Stdio::piped()),
        );
        wait_for("rows streamed", || {
            entries(&out)
                .iter()
                .any(|n| n.starts_with(".results.csv.tmp"))
        });
        std::thread::sleep(Duration::from_millis(500));
        signal(child.id(), sig);
        // The second one while the first is being handled (0: spawning `kill` alone
        // takes about a millisecond).
        std::thread::sleep(Duration::from_millis(gap_ms));
        signal(child.id(), sig);
        let o = wait_output(child, Duration::from_secs(30), &what);
        assert_eq!(o.status.code(), Some(130), "{what}: {}", stderr(&o));
        assert_complete_and_interrupted(&out, &what);
    }
}

/// `timeout 2 proper run ...`: timeout sends SIGTERM to proper and then to its own
/// process group, which proper is in.
#[test]
fn a_run_under_timeout_keeps_its_results() {
    let d = endless_run();
    let o = Command::new("timeout")
        .args(["--preserve-status", "2"])
        .arg(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--out", "out"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_complete_and_interrupted(&d.path().join("out"), "timeout");
}

/// Issue 27 item 16: two runs into the same --out at once both exited 0 and could mix
/// their files. The second is refused, naming the folder and the first run; once the
/// first has ended (even leaving its lock file, as a kill -9 does) the folder is free.
#[test]
fn a_second_run_into_a_busy_folder_is_refused() {
    let d = endless_run();
    let out = d.path().join("out");
    let first = Running::spawn(
        Command::new(env!("CARGO_BIN_EXE_proper"))
            .args(["run", "system.toml", "--out", "out"])
            .current_dir(d.path())
            .stderr(Stdio::piped()),
    );
    wait_for("the first run streams", || {
        entries(&out)
            .iter()
            .any(|n| n.starts_with(".results.csv.tmp"))
    });
    let second = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--stop-time", "1", "--out", "out"])
        .current_dir(d.path())
        .output()
        .unwrap();
    let e = stderr(&second);
    assert_eq!(second.status.code(), Some(2), "{e}");
    assert!(
        e.contains("--out out: another proper run is writing into this folder")
            && e.contains(&format!("pid {}", first.id()))
            && e.contains("run system.toml --out out"),
        "{e}"
    );
    signal(first.id(), "-INT");
    let o = wait_output(first, Duration::from_secs(30), "first run");
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_complete_and_interrupted(&out, "the first run, untouched by the second");
    // A lock file left by a process that is gone does not block.
    std::fs::write(
        out.join(".proper.lock"),
        "pid 4294967\ncommand proper run\n",
    )
    .unwrap();
    let third = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--stop-time", "1", "--out", "out"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(third.status.code(), Some(0), "{}", stderr(&third));
    assert_eq!(summary(&out)["status"], "ok");
    assert!(!out.join(".proper.lock").exists(), "released on exit");
}

/// Runs `proper run system.toml --out out` with a file size limit of `kib` KiB: writing
/// past it fails with EFBIG, as on a full disk (SIGXFSZ ignored).
fn run_with_size_limit(dir: &Path, kib: u32, stop_time: &str) -> Output {
    Command::new("sh")
        .args([
            "-c",
            &format!(
                "ulimit -f {kib}; trap '' XFSZ; exec '{}' run system.toml --stop-time {stop_time} --out out",
                env!("CARGO_BIN_EXE_proper")
            ),
        ])
        .current_dir(dir)
        .output()
        .unwrap()
}

/// The rows of a CSV after its header, as numbers (each row whole).
fn rows(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.ends_with('\n'),
        "{} ends with a whole row",
        path.display()
    );
    let mut lines = text.lines();
    let width = lines.next().unwrap().split(',').count();
    lines
        .map(|l| {
            let r: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(r.len(), width, "a whole row: {l}");
            r
        })
        .collect()
}

/// Issue 27 item 18: a full disk left summary.json describing the failed run beside the
/// earlier run's results.csv and bonds.csv, and on a fresh folder the computed part was
/// lost. Now the folder holds this run's files only: what was computed, cut at the last
/// whole row, and a summary that says where they end.
#[test]
fn a_full_disk_leaves_a_folder_of_one_run() {
    let d = endless_run();
    let out = d.path().join("out");
    // The earlier run: 5 s, rows 0..5.
    let o = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "system.toml", "--stop-time", "5", "--out", "out"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // This one writes a row each 1 ms of a 2e4 s run: far past 1 MiB.
    std::fs::write(
        d.path().join("system.toml"),
        std::fs::read_to_string(d.path().join("system.toml"))
            .unwrap()
            .replace("output_interval = 1.0", "output_interval = 1e-3"),
    )
    .unwrap();
    let o = run_with_size_limit(d.path(), 1024, "2e4");
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert!(e.contains("cannot write out/results.csv"), "{e}");
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(
        s["error"].as_str().unwrap().contains("out/results.csv"),
        "{s}"
    );
    let r = rows(&out.join("results.csv"));
    let last = r.last().unwrap()[0];
    assert!(
        last > 5.0 && last < 2e4,
        "this run's rows, not the earlier's: {last}"
    );
    assert_eq!(s["results_until_s"].as_f64(), Some(last), "{s}");
    assert!(
        e.contains(&format!("results up to t = {last} s kept in out")),
        "{e}"
    );
    // No bonds in this system: a time column only, this run's (whole) file.
    assert_eq!(
        std::fs::read_to_string(out.join("bonds.csv")).unwrap(),
        "time\n"
    );
    let listed: Vec<&str> = s["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in entries(&out) {
        assert!(listed.contains(&f.as_str()), "{f} is listed in {listed:?}");
    }
}

/// Issue 27 item 11: `--force` left the PNGs of an earlier run beside the new results.
/// The earlier run's files that this run does not write again go; the user's stay.
#[test]
fn an_earlier_runs_figures_do_not_outlive_it() {
    let d = endless_run();
    let out = d.path().join("out");
    let run = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_proper"))
            .args(["run", "system.toml", "--stop-time", "3", "--out", "out"])
            .args(extra)
            .current_dir(d.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    };
    run(&["--plot", "A.t", "--plot", "B.t"]);
    assert!(out.join("A.t.png").is_file() && out.join("B.t.png").is_file());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    run(&["--plot", "B.t", "--force"]);
    assert!(
        !out.join("A.t.png").exists(),
        "the earlier run's figure is gone"
    );
    assert!(out.join("B.t.png").is_file(), "this run's figure is there");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    let files = summary(&out)["files"].clone();
    assert!(
        files.as_array().unwrap().iter().any(|f| f == "B.t.png"),
        "the summary lists the figure: {files}"
    );
    run(&[]);
    assert!(!out.join("B.t.png").exists());
    assert_eq!(
        entries(&out),
        [
            "bonds.csv",
            "notes.txt",
            "results.csv",
            "summary.json",
            "units.csv"
        ]
    );
}
