//! The driving cycle the driver follows (`systems/class6-truck/cycle.csv`): format and
//! the phases the README and issue 4 describe.

fn cycle() -> Vec<(f64, f64)> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../systems/class6-truck/cycle.csv"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("time,speed_ref"));
    lines
        .enumerate()
        .map(|(i, line)| {
            let (t, v) = line
                .split_once(',')
                .unwrap_or_else(|| panic!("row {}: {line:?}", i + 2));
            (t.parse().unwrap(), v.parse().unwrap())
        })
        .collect()
}

fn at(rows: &[(f64, f64)], t: f64) -> f64 {
    rows.iter()
        .find(|r| (r.0 - t).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no row at {t} s"))
        .1
}

#[test]
fn cycle_file_has_the_described_phases() {
    let rows = cycle();
    assert_eq!(rows.len(), 1001);
    for (k, w) in rows.windows(2).enumerate() {
        assert!(
            (w[1].0 - w[0].0 - 0.1).abs() < 1e-9,
            "time grid broken at row {}",
            k + 2
        );
        let accel = (w[1].1 - w[0].1) / 0.1;
        assert!(
            accel.abs() <= 2.0 + 1e-6,
            "reference changes at {accel} m/s² at {} s",
            w[0].0
        );
    }
    assert!(rows.iter().all(|r| r.1 >= 0.0));
    assert!(
        rows.iter().filter(|r| r.0 <= 5.0).all(|r| r.1 == 0.0),
        "not idling until 5 s"
    );
    assert_eq!(rows.iter().map(|r| r.1).fold(0.0, f64::max), 29.0);
    assert_eq!(at(&rows, 19.5), 29.0);
    assert_eq!(at(&rows, 50.0), 29.0);
    for t in [60.0, 61.5, 63.0] {
        assert!((at(&rows, t) - 13.4).abs() < 1e-9, "30 mph phase at {t} s");
    }
    for t in [67.5, 75.0, 81.0] {
        assert!((at(&rows, t) - 22.35).abs() < 1e-9, "50 mph phase at {t} s");
    }
    assert!(
        rows.iter().filter(|r| r.0 >= 97.0).all(|r| r.1 == 0.0),
        "not stopped from 97 s"
    );
    assert_eq!(rows.last().unwrap().0, 100.0);
}
