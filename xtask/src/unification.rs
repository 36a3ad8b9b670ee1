//! A check that xtask's dependency graph has the workspace's features (see the note in
//! `xtask/Cargo.toml`): otherwise `cargo xtask test` compiles most of the graph twice,
//! once for xtask and once for the tests. Nothing breaks when it drifts, the suite only
//! gets slower, so a test watches it.

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};
    use std::process::Command;

    /// Feature sets by crate: a crate built for the host (proc-macros, build scripts) and
    /// for the target is resolved apart, and may have two.
    type FeatureSets = BTreeMap<String, BTreeSet<BTreeSet<String>>>;

    /// `name version -> feature sets` of every crate `cargo tree` lists with `args`.
    fn features(args: &[&str]) -> FeatureSets {
        let out = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
            .current_dir(crate::workspace_root())
            .args(["tree", "--prefix", "none", "-f", "{p}|{f}"])
            .args(args)
            .output()
            .expect("run cargo tree");
        assert!(
            out.status.success(),
            "cargo tree failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut map = FeatureSets::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let Some((package, feats)) = line.split_once('|') else {
                continue;
            };
            // "name vX.Y.Z (path)" -> "name vX.Y.Z".
            let key: String = package
                .split_whitespace()
                .take(2)
                .collect::<Vec<_>>()
                .join(" ");
            let feats = feats.trim_end_matches(" (*)");
            let set = feats
                .split(',')
                .filter(|f| !f.is_empty())
                .map(str::to_string)
                .collect();
            map.entry(key).or_default().insert(set);
        }
        map
    }

    #[test]
    fn xtask_builds_its_dependencies_with_the_workspace_features() {
        let xtask = features(&["-p", "xtask", "-e", "normal,build"]);
        let workspace = features(&["--workspace", "-e", "normal,build,dev"]);
        let differ: Vec<String> = xtask
            .iter()
            .filter_map(|(krate, sets)| {
                let w = workspace.get(krate)?;
                let odd: Vec<&BTreeSet<String>> = sets.difference(w).collect();
                (!odd.is_empty()).then(|| {
                    format!("{krate}: xtask builds it with {odd:?}, the workspace with {w:?}")
                })
            })
            .collect();
        assert!(
            differ.is_empty(),
            "xtask's graph has other features than the workspace's, so `cargo xtask test` \
             compiles these (and every crate above them) twice; add the features to \
             xtask/Cargo.toml:\n{}",
            differ.join("\n")
        );
    }
}
