//! `report.md`: the reduction in words and tables — threshold or targets, element and
//! state counts, accuracy of the outputs of interest, speed side by side, what was
//! removed and refused, differences from a reference list, the ranking.

use std::collections::BTreeSet;

use super::{ReduceReport, display_unit, speedup_text};

/// A number in a table: 4 decimals, or 3 significant digits in exponent form when very
/// large or small.
pub(crate) fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e4 || x.abs() < 1e-3 {
        format!("{x:.3e}")
    } else {
        format!("{x:.4}")
    }
}

/// The text of `report.md`.
pub fn reduce_report(r: &ReduceReport) -> String {
    let mut md = String::new();
    md.push_str(&format!("# Reduction of `{}`\n\n", r.system.display()));
    match r.threshold {
        Some(t) => md.push_str(&format!(
            "MORA threshold: keep {t} % of the total activity ({} J).\n\n",
            fmt_num(r.ranking.total_j)
        )),
        None if !r.targets.is_empty() => md.push_str(&format!(
            "Automatic elimination in activity order with targets: {}.\n\n",
            r.targets.join(", ")
        )),
        None => {}
    }
    if !r.removed_by_pattern.is_empty() {
        let quoted: Vec<String> = r
            .removed_by_pattern
            .iter()
            .map(|p| format!("`{p}`"))
            .collect();
        md.push_str(&format!(
            "Removed by pattern{}: {} (total activity {} J).\n\n",
            if r.threshold.is_some() {
                ", besides the threshold's"
            } else {
                ""
            },
            quoted.join(", "),
            fmt_num(r.ranking.total_j)
        ));
    }
    md.push_str(&format!(
        "Elements: **{} -> {}** ({} removed). Continuous states: **{} -> {}**.\n\n",
        r.elements.0,
        r.elements.1,
        r.removed.len(),
        r.evaluation.states_full.values().sum::<i64>(),
        r.evaluation.states_reduced.values().sum::<i64>()
    ));
    if !r.evaluation.states_unknown.is_empty() {
        md.push_str(&format!(
            "States not counted for {}: no energy annotation `statesVariable`, no `ModelStructure/Derivatives` and no `n_states` output declares them.\n\n",
            r.evaluation.states_unknown.join(", ")
        ));
    }
    for f in &r.internal_steps {
        md.push_str(&format!(
            "Internal step of {}: {:e} s -> {:e} s (the reduced configuration refused {:e} s: {}).\n\n",
            f.unit, f.from, f.to, f.from, f.reason
        ));
    }
    md.push_str("| unit | states full | states reduced | counted from |\n|---|---|---|---|\n");
    for (u, n) in &r.evaluation.states_full {
        md.push_str(&format!(
            "| {u} | {n} | {} | {} |\n",
            r.evaluation.states_reduced.get(u).copied().unwrap_or(*n),
            r.evaluation.state_sources.get(u).map_or("", String::as_str)
        ));
    }
    md.push_str("\n## Accuracy (reduced vs full, same step)\n\n| output | unit | RMS | max | NRMS | final full | final reduced | final error (% of full range) |\n|---|---|---|---|---|---|---|---|\n");
    for o in &r.evaluation.comparison.outputs {
        let (shown, f) = display_unit(&o.name, &o.unit, &r.display_units);
        md.push_str(&format!(
            "| {} | {shown} | {} | {} | {:.3e} | {} | {} | {:.3} % |\n",
            o.name,
            fmt_num(o.rms * f),
            fmt_num(o.max_abs * f),
            o.nrms,
            fmt_num(o.final_full * f),
            fmt_num(o.final_reduced * f),
            100.0 * o.final_error
        ));
    }
    for (n, why) in &r.evaluation.comparison.missing {
        md.push_str(&format!("\n- {n}: not compared ({why})"));
    }
    md.push_str("\nNRMS and the final error are relative to the full signal's range (max - min over the run), so a signal that ends near zero is not read as a large relative error.\n");
    md.push_str("\n![full vs reduced](full-vs-reduced.png)\n\n## Speed\n\n| setup | step full (s) | step reduced (s) | wall full (s) | wall reduced (s) | speed-up | real-time factor full | reduced |\n|---|---|---|---|---|---|---|---|\n");
    for t in &r.timing {
        md.push_str(&format!(
            "| {} | {:e} | {:e} | {:.4} | {:.4} | **{}** | {:.0} | {:.0} |\n",
            t.setup,
            t.full_step,
            t.reduced_step,
            t.full_s,
            t.reduced_s,
            speedup_text(t),
            t.full_real_time_factor,
            t.reduced_real_time_factor
        ));
    }
    if let Some((sf, sr)) = &r.accurate_steps {
        md.push_str("\nAccurate-step search (largest ladder step at which the system runs and every output of interest stays within the NRMS tolerance of the full model at its own step; an accuracy criterion, not a stability test):\n\n");
        for (label, s) in [("full", sf), ("reduced", sr)] {
            let tried: Vec<String> = s.tried.iter().map(|(h, o)| format!("{h:e}: {o}")).collect();
            md.push_str(&format!(
                "- {label}: {:e} s (tried {})\n",
                s.step,
                tried.join("; ")
            ));
        }
    }
    if let Some(note) = &r.step_search_note {
        md.push_str(&format!(
            "\nAccurate-step search: no timing at each one's largest accurate step, {note}\n"
        ));
    }
    if let Some(d) = &r.dissipation {
        md.push_str(&dissipation_section(
            d,
            &r.evaluation.comparison,
            &r.display_units,
        ));
    }
    if let Some(t) = &r.tuned {
        md.push_str(&tuned_section(t, &r.display_units));
    }
    md.push_str(&loaded_section(r));
    md.push_str(&super::curve::markdown(&r.accuracy_curve));
    md.push_str("\n## Removed elements\n\n");
    for u in &r.units {
        md.push_str(&format!(
            "- **{}**: {}\n",
            u.unit,
            if u.removed.is_empty() {
                "(none)".into()
            } else {
                u.removed.join(", ")
            }
        ));
        for (e, why) in &u.refused {
            md.push_str(&format!("  - kept {e}: {why}\n"));
        }
    }
    if !r.not_removable.is_empty() {
        md.push_str(&format!(
            "\nBelow the threshold but not removable (no removal switch): {}\n",
            r.not_removable.join(", ")
        ));
    }
    if !r.expected_kept.is_empty() {
        md.push_str("\n## Differences from the expected kept list\n");
        let rank = |e: &str| r.ranking.get(e).map_or(0, |x| x.rank);
        for (rows, what, none) in [
            (
                &r.differences_from_expected,
                "Kept in the reference (paper) reduction, removed here",
                "No element of the expected kept list was removed.",
            ),
            (
                &r.kept_not_expected,
                "Kept here, removed in the reference (not in its kept list)",
                "Every element kept here is in the expected kept list.",
            ),
        ] {
            if rows.is_empty() {
                md.push_str(&format!("\n{none}\n"));
                continue;
            }
            md.push_str(&format!(
                "\n{what}, {}:\n\n| element | rank | activity index (%) |\n|---|---|---|\n",
                rows.len()
            ));
            for (e, ai) in rows {
                md.push_str(&format!("| {e} | {} | {ai:.4e} |\n", rank(e)));
            }
        }
    }
    if !r.auto_steps.is_empty() {
        md.push_str("\n## Automatic search\n\n| # removed | added | meets targets | measured | note |\n|---|---|---|---|---|\n");
        for s in &r.auto_steps {
            let m: Vec<&str> = s.measured.iter().map(|m| m.shown.as_str()).collect();
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                s.removed_count,
                s.added,
                s.meets_targets,
                m.join("; "),
                s.note
            ));
        }
    }
    md.push_str("\n## Ranking\n\n![activity](activity.png)\n\n| rank | element | unit | kind | activity (J) | index (%) | cumulative (%) | removed |\n|---|---|---|---|---|---|---|---|\n");
    let removed: BTreeSet<&String> = r.removed.iter().collect();
    for e in &r.ranking.elements {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.4e} | {:.4} | {} |\n",
            e.rank,
            e.element,
            e.unit,
            e.kind,
            fmt_num(e.activity_j),
            e.activity_index,
            e.cumulative,
            if removed.contains(&e.element) {
                "yes"
            } else {
                ""
            }
        ));
    }
    md.push_str(&format!(
        "\nReduced system: `{}` (FMUs in `fmus/`).\n",
        r.reduced_system.display()
    ));
    md
}

/// The removed elements that carry load or were never exercised (`crate::loaded`), each
/// with why, and those `--keep-loaded` kept.
fn loaded_section(r: &ReduceReport) -> String {
    if r.loaded.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n## Warning: low activity, but load-bearing or never exercised\n\nActivity ranks what an element does with power; these elements carry force at little power, or the scenario never exercised them (rule: a zero-effort removal whose peak generalized force is at least {:.0} % of the largest one kept on the same coordinate; or an effort that stayed 0 while an input of its unit never left 0).\n\n",
        100.0 * crate::loaded::LOADED_FRACTION
    );
    for l in &r.loaded {
        let what = if l.kept {
            "kept (--keep-loaded)"
        } else {
            "**removed**"
        };
        md.push_str(&format!("- {what} {}\n", l.message));
    }
    if r.loaded.iter().any(|l| !l.kept) {
        md.push_str("\n`proper reduce --keep-loaded` keeps them.\n");
    }
    md
}

/// The cheapest faithful settings of both systems, their errors against the reference and
/// the search.
fn tuned_section(
    t: &crate::evaluation::tune::TunedPair,
    units: &std::collections::BTreeMap<String, String>,
) -> String {
    let mut md = String::from("\n## Cheapest faithful settings\n\n");
    md.push_str(&format!(
        "Each system's fastest setup (communication step; every layer unit's scheme and tolerance, every unit's internal step) whose outputs of interest stay within NRMS {} of that system at the system file's settings and whose fuel stays within {} % of it. Written to `full-tuned.toml` and `system.toml`: a plain `proper run` of each is the fast, faithful setup.\n\n",
        t.criterion.nrms,
        100.0 * t.criterion.final_rel
    ));
    md.push_str("| system | scheme | step (s) | wall (s), fastest of the rounds | real-time factor | speed RMS vs full reference | fuel error vs full reference |\n|---|---|---|---|---|---|---|\n");
    for (label, tuned, cmp, wall, rtf) in [
        (
            "full",
            &t.full,
            &t.full_vs_reference,
            t.timing.full_s,
            t.timing.full_real_time_factor,
        ),
        (
            "reduced",
            &t.reduced,
            &t.reduced_vs_reference,
            t.timing.reduced_s,
            t.timing.reduced_real_time_factor,
        ),
    ] {
        let speed = cmp
            .outputs
            .iter()
            .find(|o| o.unit == "m/s")
            .map(|o| {
                let (u, f) = super::display_unit(&o.name, &o.unit, units);
                format!("{} {u} ({})", fmt_num(o.rms * f), o.name)
            })
            .unwrap_or_else(|| "-".into());
        let fuel = cmp
            .outputs
            .iter()
            .find(|o| o.name.contains("fuel"))
            .map(|o| format!("{:+.3} %", 100.0 * o.final_rel))
            .unwrap_or_else(|| "-".into());
        md.push_str(&format!(
            "| {label} | {} | {:e} | {wall:.4} | {rtf:.0} | {speed} | {fuel} |\n",
            tuned.scheme, tuned.step
        ));
    }
    md.push_str(&format!(
        "\nSpeed-up at equal accuracy: **{}** (side by side, alternating, fastest of the rounds).\n\nSearch (scheme at step: outcome, wall time of that run):\n\n",
        super::speedup_text(&t.timing)
    ));
    for (label, tuned) in [("full", &t.full), ("reduced", &t.reduced)] {
        let tried: Vec<String> = tuned
            .tried
            .iter()
            .map(|c| {
                format!(
                    "{} at {:e} s: {} ({:.3} s)",
                    c.scheme, c.step, c.outcome, c.wall_s
                )
            })
            .collect();
        md.push_str(&format!("- {label}: {}\n", tried.join("; ")));
    }
    md
}

/// The dissipation transfers and the accuracy with and without them.
fn dissipation_section(
    d: &super::DissipationReport,
    with: &crate::compare::Comparison,
    units: &std::collections::BTreeMap<String, String>,
) -> String {
    let mut md = String::from(
        "\n## Dissipation preserved\n\nEach removed resistance's dissipation over the scenario moved onto the kept resistance on the same flow (parallel rows in the reduced model) whose power is most like it, by scaling that one's effort law (`<var>.dissipation_scale` in `system.toml`).\n\n| unit | removed | onto | energy (J) | scale | power similarity |\n|---|---|---|---|---|---|\n",
    );
    for t in &d.transfers {
        md.push_str(&format!(
            "| {} | {} | {} | {:.4e} | {:.6} | {:.3} |\n",
            t.unit, t.from, t.to, t.energy_j, t.scale, t.similarity
        ));
    }
    if d.transfers.is_empty() {
        md.push_str(
            "| (none: no removed resistance shares its flow with a kept one) | | | | | |\n",
        );
    }
    md.push_str("\n| output | RMS with | RMS without | final error with | final error without |\n|---|---|---|---|---|\n");
    for o in &with.outputs {
        let Some(w) = d.without.get(&o.name) else {
            continue;
        };
        let (unit, f) = super::display_unit(&o.name, &o.unit, units);
        // A cumulative output (fuel) relative to its final value, the others to their range.
        let (a, b, of) = if o.name.contains("fuel") {
            (o.final_rel, w.final_rel, "of the final value")
        } else {
            (o.final_error, w.final_error, "of the range")
        };
        md.push_str(&format!(
            "| {} | {} {unit} | {} {unit} | {:+.3} % {of} | {:+.3} % {of} |\n",
            o.name,
            fmt_num(o.rms * f),
            fmt_num(w.rms * f),
            100.0 * a,
            100.0 * b
        ));
    }
    md
}
