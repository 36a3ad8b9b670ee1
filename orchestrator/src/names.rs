//! Name helpers: nearest-name suggestions for error messages and glob matching for the
//! `[record]` patterns.

/// Levenshtein distance over chars, case-insensitive.
fn distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// Up to three candidates nearest to `wanted`, best first; only reasonably close ones
/// (or those containing `wanted` as a substring).
pub fn nearest<'a>(wanted: &str, candidates: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let len = wanted.chars().count();
    let limit = if len <= 3 { 1 } else { (len / 3).max(2) };
    let lw = wanted.to_lowercase();
    let mut scored: Vec<(usize, &str)> = candidates
        .into_iter()
        .filter_map(|c| {
            let d = distance(wanted, c);
            let lc = c.to_lowercase();
            let contains = lw.chars().count() >= 3
                && lc.chars().count() >= 3
                && (lc.contains(&lw) || lw.contains(&lc));
            (d <= limit || contains).then_some((if contains { d.min(limit) } else { d }, c))
        })
        .collect();
    scored.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.cmp(y.1)));
    scored.dedup_by(|x, y| x.1 == y.1);
    scored
        .into_iter()
        .take(3)
        .map(|(_, c)| c.to_string())
        .collect()
}

/// " (did you mean 'x' or 'y'?)" or "".
pub fn did_you_mean(suggestions: &[String]) -> String {
    match suggestions {
        [] => String::new(),
        [one] => format!(" (did you mean '{one}'?)"),
        many => {
            let quoted: Vec<String> = many.iter().map(|s| format!("'{s}'")).collect();
            format!(" (did you mean {}?)", quoted.join(" or "))
        }
    }
}

/// Glob match with `*` (any run) and `?` (one char).
pub fn glob_match(pattern: &str, text: &str) -> bool {
    let p: Vec<char> = pattern.chars().collect();
    let t: Vec<char> = text.chars().collect();
    let (mut pi, mut ti) = (0, 0);
    let (mut star, mut mark) = (None, 0);
    while ti < t.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == t[ti]) {
            pi += 1;
            ti += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some(pi);
            mark = ti;
            pi += 1;
        } else if let Some(s) = star {
            pi = s + 1;
            mark += 1;
            ti = mark;
        } else {
            return false;
        }
    }
    while pi < p.len() && p[pi] == '*' {
        pi += 1;
    }
    pi == p.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions_rank_by_distance() {
        let names = ["speed", "torque", "fuel_mass", "fuel_rate", "throttle"];
        assert_eq!(nearest("sped", names), vec!["speed"]);
        assert_eq!(nearest("fuel", names), vec!["fuel_mass", "fuel_rate"]);
        assert!(nearest("zzzzzzzz", names).is_empty());
    }

    #[test]
    fn globs() {
        assert!(glob_match("*", "A.x"));
        assert!(glob_match("Engine.*", "Engine.speed"));
        assert!(!glob_match("Engine.*", "Driver.speed"));
        assert!(glob_match(
            "*.activity",
            "Drivetrain.Transmission.B1.activity"
        ));
        assert!(glob_match("A.?", "A.x"));
        assert!(!glob_match("A.?", "A.xy"));
    }
}
