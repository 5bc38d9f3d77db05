//! Who covered Init (issue 23): each source's share of a certificate's cover proof — per
//! player for the game's recordings, whose source name is the player's. The share of a source
//! is the volume of the covered cells assigned to its trajectories over the volume of all
//! covered cells (DESIGN.md §2.2; a cell is assigned to one trajectory, so the shares sum to
//! one), next to its trajectories in the certificate.

use serde::Serialize;

use crate::format::Certificate;

/// One source's part of a certificate's cover.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Share {
    /// Source kind (`human`, `operator-model`, `planner`, `external`).
    pub kind: String,
    /// Source name: the player's for the game's recordings; `playsafe-blend` for blends.
    pub name: String,
    /// Its trajectories in the certificate.
    pub trajectories: usize,
    /// Covered cells assigned to them.
    pub cells: usize,
    /// Their volume over the volume of all covered cells (the shares sum to 1).
    pub share: f64,
    /// Their volume over Init's (its bounding box's, for a disk), at most the certified
    /// covered fraction.
    pub of_init: f64,
}

/// The shares of `cert`'s cover, largest first (ties by kind and name). Cells naming no
/// trajectory of the certificate are not counted.
pub fn shares(cert: &Certificate) -> Vec<Share> {
    let volume =
        |lo: &[f64], hi: &[f64]| -> f64 { lo.iter().zip(hi).map(|(a, b)| b - a).product() };
    let mut out: Vec<Share> = Vec::new();
    let key = |t: usize| {
        cert.trajectories
            .iter()
            .find(|x| x.id == t)
            .map(|x| (x.source.kind.clone(), x.source.name.clone()))
    };
    for t in &cert.trajectories {
        let (kind, name) = (t.source.kind.clone(), t.source.name.clone());
        match out.iter_mut().find(|s| s.kind == kind && s.name == name) {
            Some(s) => s.trajectories += 1,
            None => out.push(Share {
                kind,
                name,
                trajectories: 1,
                cells: 0,
                share: 0.0,
                of_init: 0.0,
            }),
        }
    }
    let mut total = 0.0;
    let mut all = 0.0;
    for c in &cert.coverage.cells {
        all += volume(&c.lower, &c.upper);
        if c.verdict != "covered" {
            continue;
        }
        let Some((kind, name)) = c.trajectory.and_then(key) else {
            continue;
        };
        let v = volume(&c.lower, &c.upper);
        total += v;
        if let Some(s) = out.iter_mut().find(|s| s.kind == kind && s.name == name) {
            s.cells += 1;
            s.share += v;
            s.of_init += v;
        }
    }
    for s in &mut out {
        s.share = if total > 0.0 { s.share / total } else { 0.0 };
        s.of_init = if all > 0.0 { s.of_init / all } else { 0.0 };
    }
    out.sort_by(|a, b| {
        b.share
            .total_cmp(&a.share)
            .then_with(|| (&a.kind, &a.name).cmp(&(&b.kind, &b.name)))
    });
    out
}

/// The shares as CSV: a header, then one row per source (names quoted, `"` doubled).
pub fn csv(shares: &[Share]) -> String {
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    let mut out = String::from("kind,name,trajectories,cells,share,of_init\n");
    for s in shares {
        out += &format!(
            "{},{},{},{},{},{}\n",
            quote(&s.kind),
            quote(&s.name),
            s.trajectories,
            s.cells,
            s.share,
            s.of_init
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cert(name: &str) -> Certificate {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../certificates")
                .join(format!("{name}.cert.json")),
        )
        .unwrap();
        serde_json::from_str(&text).unwrap()
    }

    #[test]
    fn shares_sum_to_one_and_count_every_trajectory() {
        for name in ["rigid-object-wide", "car-heading", "point-mass-velocity"] {
            let c = cert(name);
            let s = shares(&c);
            let sum: f64 = s.iter().map(|x| x.share).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{name}: {sum}");
            assert_eq!(
                s.iter().map(|x| x.trajectories).sum::<usize>(),
                c.trajectories.len()
            );
            let covered: usize = c
                .coverage
                .cells
                .iter()
                .filter(|x| x.verdict == "covered")
                .count();
            assert_eq!(s.iter().map(|x| x.cells).sum::<usize>(), covered);
            assert!(s.windows(2).all(|w| w[0].share >= w[1].share));
            // A complete cover of a box: the covered cells are all of it.
            let of_init: f64 = s.iter().map(|x| x.of_init).sum();
            assert!((of_init - 1.0).abs() < 1e-9, "{name}: {of_init}");
        }
    }

    #[test]
    fn players_are_told_apart_by_name_and_csv_quotes_them() {
        let mut c = cert("rigid-object-wide");
        for (i, t) in c.trajectories.iter_mut().enumerate() {
            t.source.kind = "human".into();
            t.source.name = if i % 2 == 0 {
                "ann".into()
            } else {
                "bo, \"b\"".into()
            };
        }
        let s = shares(&c);
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|x| x.kind == "human"));
        let text = csv(&s);
        assert!(text.starts_with("kind,name,trajectories,cells,share,of_init\n"));
        assert!(text.contains("\"bo, \"\"b\"\"\""), "{text}");
        assert_eq!(text.lines().count(), 3);
    }
}
