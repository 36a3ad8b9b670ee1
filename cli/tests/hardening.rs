//! Issue 13 through the `proper` binary, with the C fixture FMU of test-fmus (no FMU build
//! needed): a full TMPDIR while extracting (exit 3, a message that says so), an FMU whose
//! description is LZMA-compressed, and an infinite stop time.

use std::path::Path;
use std::process::Command;

use crate::common::{proper, stderr};

const SYSTEM: &str = r#"
[experiment]
stop_time = 1
step = 0.5
[[units]]
name = "A"
fmu = "wide.fmu"
"#;

fn folder() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    test_fmus::write_wide(&d.path().join("wide.fmu")).unwrap();
    std::fs::write(d.path().join("system.toml"), SYSTEM).unwrap();
    d
}

/// Issue 13: a full TMPDIR reported "entry 'binaries/linux64/Driver.so' is corrupt: No
/// space left on device" (exit 2). The TMPDIR is a 4 kB tmpfs in a private mount
/// namespace (`unshare -m`, needs root), so nothing outside the test sees it.
///
/// Issue 27: with `--isolate` the unit's own process extracts the FMU, and the same full
/// disk exited 2 (the kind of failure was lost on the way back): the same failure must
/// give the same exit code.
#[test]
fn a_full_tmpdir_says_no_space_left_while_extracting_and_exits_3() {
    for isolate in ["", "--isolate"] {
        full_tmpdir_run(isolate);
    }
}

fn full_tmpdir_run(isolate: &str) {
    let d = folder();
    let tiny = d.path().join("tiny tmp");
    std::fs::create_dir(&tiny).unwrap();
    let script = format!(
        "mount -t tmpfs -o size=4k tmpfs \"$1\" || exit 99; TMPDIR=\"$1\" '{}' run system.toml {isolate} --out out; code=$?; ls -A \"$1\"; exit $code",
        env!("CARGO_BIN_EXE_proper")
    );
    let o = Command::new("unshare")
        .args(["-m", "sh", "-c", &script, "sh"])
        .arg(&tiny)
        .current_dir(d.path())
        .output();
    let o = match o {
        Ok(o) if o.status.code() != Some(99) && !stderr(&o).contains("unshare:") => o,
        other => {
            skip_or_fail!("skipping: cannot mount a private tmpfs (unshare -m, root): {other:?}");
            return;
        }
    };
    assert_eq!(o.status.code(), Some(3), "{isolate}: {}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("no space left while extracting")
            && e.contains("wide.fmu into")
            && e.contains("tiny tmp"),
        "{e}"
    );
    assert!(!e.contains("is corrupt"), "{e}");
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        "",
        "left in TMPDIR"
    );
}

/// Issue 13: an LZMA-compressed modelDescription.xml was reported as "has no
/// modelDescription.xml at its root".
#[test]
fn an_lzma_compressed_description_is_named_as_such() {
    let d = folder();
    let fmu = d.path().join("wide.fmu");
    // Relabel every entry's compression method as LZMA (14), as another zip tool would
    // have written it: local headers (offset 8) and central directory (offset 10).
    let mut bytes = std::fs::read(&fmu).unwrap();
    for i in 0..bytes.len().saturating_sub(12) {
        let at = match &bytes[i..i + 4] {
            b"PK\x03\x04" => i + 8,
            b"PK\x01\x02" => i + 10,
            _ => continue,
        };
        bytes[at..at + 2].copy_from_slice(&14u16.to_le_bytes());
    }
    std::fs::write(&fmu, bytes).unwrap();
    for verb in ["validate", "inspect"] {
        let o = proper(&[verb, "wide.fmu"], d.path());
        assert_ne!(o.status.code(), Some(0), "{verb}");
        let e = stderr(&o);
        assert!(
            e.contains("compressed with an unsupported method (LZMA, zip method 14)"),
            "{verb}: {e}"
        );
        assert!(!e.contains("no modelDescription.xml"), "{verb}: {e}");
    }
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("unsupported method (LZMA"),
        "{}",
        stderr(&o)
    );
}

/// Issue 13: `--stop-time inf` said "must be greater than start_time".
#[test]
fn an_infinite_stop_time_is_refused_as_not_finite() {
    let d = folder();
    for verb in [&["run", "system.toml"][..], &["simulate", "wide.fmu"][..]] {
        let mut args = verb.to_vec();
        args.extend(["--out", "out", "--stop-time", "inf"]);
        let o = proper(&args, d.path());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("must be finite"),
            "{args:?}: {}",
            stderr(&o)
        );
        assert!(
            !stderr(&o).contains("greater than"),
            "{args:?}: {}",
            stderr(&o)
        );
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// A long run of the fixture (2e6 steps): enough to kill it or fill its disk part-way.
fn long_system(d: &Path) {
    std::fs::write(
        d.join("long.toml"),
        SYSTEM
            .replace("stop_time = 1", "stop_time = 2000")
            .replace("step = 0.5", "step = 1e-3"),
    )
    .unwrap();
}

fn hidden_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

/// Issue 13: a run killed in a folder holding an earlier result left results.csv of one
/// run beside summary.json of the other (`status ok`). Now summary.json says `running`
/// (with the run's id) before anything is replaced; the next run removes the killed one's
/// temporary files.
#[test]
fn a_run_killed_part_way_leaves_a_folder_that_says_so() {
    let d = folder();
    long_system(d.path());
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let first = summary(&d.path().join("out"));
    assert_eq!(first["status"], "ok");
    let mut child = Command::new(env!("CARGO_BIN_EXE_proper"))
        .args(["run", "long.toml", "--out", "out"])
        .current_dir(d.path())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Until the killed run has started writing its results.
    let started = std::time::Instant::now();
    // (the streamed results' temporary, created after the running summary is in place).
    while !hidden_files(&d.path().join("out"))
        .iter()
        .any(|n| n.starts_with(".results.csv.tmp-"))
    {
        assert!(
            started.elapsed().as_secs() < 60,
            "the run never started writing"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let killed = summary(&d.path().join("out"));
    assert_eq!(killed["status"], "running", "{killed}");
    assert_ne!(killed["run_id"], first["run_id"]);
    assert_eq!(killed["files"], serde_json::json!(["summary.json"]));
    assert!(!hidden_files(&d.path().join("out")).is_empty());
    // The next run accepts the folder, ends ok and removes the dead run's temporaries.
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(summary(&d.path().join("out"))["status"], "ok");
    assert_eq!(hidden_files(&d.path().join("out")), Vec::<String>::new());
}

/// Issue 13: after a full disk the folder held bonds.csv and summary.json (`status ok`,
/// `final_time_s 0.5`) of the earlier run. Here results.csv outgrows a 1 MiB file-size
/// limit (EFBIG, as a full disk fails a write): the summary says the run failed.
#[test]
fn a_run_whose_results_cannot_be_written_does_not_leave_the_earlier_summary() {
    let d = folder();
    long_system(d.path());
    let o = proper(&["run", "system.toml", "--out", "out"], d.path());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let first = summary(&d.path().join("out"));
    let o = Command::new("sh")
        .args([
            "-c",
            &format!(
                "ulimit -f 1024; trap '' XFSZ; exec '{}' run long.toml --out out",
                env!("CARGO_BIN_EXE_proper")
            ),
        ])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let after = summary(&d.path().join("out"));
    assert_ne!(after["run_id"], first["run_id"], "{after}");
    assert_eq!(after["status"], "failed", "{after}");
    assert_eq!(hidden_files(&d.path().join("out")), Vec::<String>::new());
}
