//! Tests of the data binding (DESIGN.md §4.1): the shipped certificates against the shipped
//! datasets, mutations of what they cite, hostile names and files; hand-built MCAP files in
//! `built`.

mod built;

use super::*;
use sha2::{Digest, Sha256};
use std::os::unix::fs::symlink;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What a [`Cited`] borrows.
#[derive(Clone)]
struct Own {
    id: u64,
    file: String,
    sha256: String,
    episode: u64,
    kind: String,
    name: String,
    h: f64,
    q: Vec<Vec<f64>>,
    omega: Vec<Vec<f64>>,
}

impl Own {
    fn cited(&self) -> Cited<'_> {
        Cited {
            id: self.id,
            file: &self.file,
            sha256: &self.sha256,
            episode: self.episode,
            kind: &self.kind,
            name: &self.name,
            h: self.h,
            q: &self.q,
            omega: &self.omega,
        }
    }
}

const CERTS: [&str; 8] = [
    "car-sbend",
    "car-wide",
    "corridors",
    "point-mass",
    "quadrotor-2d",
    "rigid-object",
    "rigid-object-maze",
    "rigid-object-wide",
];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The trajectories of a shipped certificate, read with `serde_json::Value`.
fn shipped(cert: &str) -> Vec<Own> {
    let path = repo().join(format!("certificates/{cert}.cert.json"));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let h = v["scenario"]["h"].as_f64().unwrap();
    let rows = |x: &serde_json::Value| -> Vec<Vec<f64>> {
        let row = |r: &serde_json::Value| -> Vec<f64> {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        x.as_array().unwrap().iter().map(row).collect()
    };
    let text = |x: &serde_json::Value| x.as_str().unwrap().to_string();
    let trajectories = v["trajectories"].as_array().unwrap();
    let own = |t: &serde_json::Value| Own {
        id: t["id"].as_u64().unwrap(),
        file: text(&t["source"]["file"]),
        sha256: text(&t["source"]["sha256"]),
        episode: t["source"]["episode"].as_u64().unwrap(),
        kind: text(&t["source"]["kind"]),
        name: text(&t["source"]["name"]),
        h,
        q: rows(&t["q"]),
        omega: rows(&t["omega"]),
    };
    trajectories.iter().map(own).collect()
}

fn check(root: &Path, owns: &[Own]) -> Result<Provenance, String> {
    let cited: Vec<Cited> = owns.iter().map(Own::cited).collect();
    check_provenance(root, &cited)
}

fn sha(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

/// The error for `owns`, which must not name the hash of any file it cites.
fn reject(root: &Path, owns: &[Own]) -> String {
    let e = check(root, owns).unwrap_err();
    for o in owns {
        if let Ok(bytes) = files::read_capped(&root.join(&o.file), 1 << 30) {
            assert!(!e.contains(&sha(&bytes)), "the error names a hash: {e}");
        }
    }
    e
}

/// The rigid object's certificate: episode 0 of an operator-model file.
fn rigid() -> Own {
    shipped("rigid-object").remove(0)
}

const RIGID: &str = "datasets/rigid-object/operator-model/operator-model.mcap";

#[test]
fn every_shipped_certificate_matches_its_data() {
    let mut all = Vec::new();
    for cert in CERTS {
        let owns = shipped(cert);
        let n = owns.len();
        let files = owns
            .iter()
            .map(|o| &o.file)
            .collect::<std::collections::BTreeSet<_>>()
            .len();
        assert_eq!(
            check(&repo(), &owns),
            Ok(Provenance::Checked {
                files,
                trajectories: n
            }),
            "{cert}"
        );
        all.extend(owns);
    }
    // Another spelling of a name leads to the same file, which is read once.
    let mut again = all[0].clone();
    again.file = format!("./{}", again.file.replace('/', "//"));
    all.push(again);
    let n = all.len();
    let files = all
        .iter()
        .map(|o| o.file.trim_start_matches("./").replace("//", "/"))
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let got = check(&repo(), &all);
    assert_eq!(
        got,
        Ok(Provenance::Checked {
            files,
            trajectories: n
        })
    );
}

/// Prints how long the binding of each shipped certificate takes (best of three).
#[test]
fn provenance_timing() {
    for cert in CERTS {
        let owns = shipped(cert);
        let best = (0..3)
            .map(|_| {
                let t = Instant::now();
                check(&repo(), &owns).unwrap();
                t.elapsed()
            })
            .min()
            .unwrap();
        let bytes = std::fs::metadata(repo().join(&owns[0].file)).unwrap().len();
        eprintln!("provenance of {cert} ({bytes} bytes): {best:?}");
    }
}

#[test]
fn the_episode_is_bound() {
    let mut o = rigid();
    o.episode = 999;
    let e = reject(&repo(), &[o.clone()]);
    assert_eq!(
        e,
        format!("trajectory 0: {RIGID}: episode 999 is not in the file")
    );
    o.episode = 1;
    let e = reject(&repo(), &[o]);
    assert!(
        e.starts_with(&format!("trajectory 0: {RIGID} episode 1")),
        "{e}"
    );
}

#[test]
fn another_shipped_file_with_its_true_hash_is_rejected() {
    for (file, why) in [
        (
            "datasets/rigid-object-wide/operator-model/operator-model.mcap",
            "step 0: omega[",
        ),
        (
            "datasets/rigid-object/planner/rigid-object.mcap",
            "source kind",
        ),
        (
            "datasets/rigid-object/external/steer-below.mcap",
            "source kind",
        ),
    ] {
        let mut o = rigid();
        o.file = file.into();
        o.sha256 = sha(&std::fs::read(repo().join(file)).unwrap());
        let e = reject(&repo(), &[o]);
        assert!(
            e.starts_with(&format!("trajectory 0: {file} episode 0")),
            "{e}"
        );
        assert!(e.contains(why), "{e}");
    }
}

#[test]
fn the_source_kind_and_name_are_bound() {
    let mut o = rigid();
    o.kind = "human".into();
    assert_eq!(
        reject(&repo(), &[o]),
        format!(
            "trajectory 0: {RIGID} episode 0: source kind \"human\" in the certificate, \
             \"operator-model\" recorded"
        )
    );
    let mut o = rigid();
    o.name = "operator-model-1".into();
    assert_eq!(
        reject(&repo(), &[o]),
        format!(
            "trajectory 0: {RIGID} episode 0: source name \"operator-model-1\" in the \
             certificate, \"operator-model-0\" recorded"
        )
    );
}

#[test]
fn h_is_bound() {
    let mut o = rigid();
    o.h = o.h.next_up();
    let e = reject(&repo(), &[o.clone()]);
    let want = format!("h = {} in the certificate, {} recorded", o.h, rigid().h);
    assert!(e.ends_with(&want), "{e}");
}

#[test]
fn q_and_omega_are_bound_bit_for_bit() {
    let mut o = rigid();
    let (old, new) = (o.q[17][2], o.q[17][2] + 1e-9);
    o.q[17][2] = new;
    assert_eq!(
        reject(&repo(), &[o]),
        format!(
            "trajectory 0: {RIGID} episode 0, step 17: q[2] = {new} in the certificate, {old} \
             recorded"
        )
    );
    let mut o = rigid();
    let last = o.q.len() - 1;
    o.q[last][0] = o.q[last][0].next_up();
    let e = reject(&repo(), &[o]);
    assert!(e.contains(&format!("step {last}: q[0] = ")), "{e}");
    let mut o = rigid();
    o.omega[5][1] = o.omega[5][1].next_down();
    let e = reject(&repo(), &[o]);
    assert!(e.contains("step 5: omega[1] = "), "{e}");
    let mut o = rigid();
    o.q[3].push(0.0);
    let e = reject(&repo(), &[o]);
    assert!(
        e.ends_with("step 3: q has 5 entries in the certificate, 4 recorded"),
        "{e}"
    );
    // An input past the recording's last one: the terminal sample has none.
    let mut o = rigid();
    o.omega.push(vec![0.0, 0.0]);
    let e = reject(&repo(), &[o]);
    assert!(e.contains("omega is null in the recording"), "{e}");
    // More samples than recorded.
    let mut o = rigid();
    o.q.extend(vec![vec![0.0; 4]; 100_000]);
    let e = reject(&repo(), &[o]);
    assert!(
        e.contains("q[0] = 0 in the certificate") || e.contains("samples"),
        "{e}"
    );
}

/// A copy of the rigid object's dataset under a temporary root, changed by `f`, with its hash.
fn damaged(f: impl Fn(&mut Vec<u8>)) -> (tempfile::TempDir, Own) {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(repo().join(RIGID)).unwrap();
    f(&mut bytes);
    let path = dir.path().join(RIGID);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, &bytes).unwrap();
    let mut o = rigid();
    o.sha256 = sha(&bytes);
    (dir, o)
}

/// A change to a file's bytes.
type Damage<'a> = &'a dyn Fn(&mut Vec<u8>);

#[test]
fn a_damaged_copy_is_rejected_even_with_its_hash() {
    let (dir, o) = damaged(|_| {});
    assert!(check(dir.path(), &[o]).is_ok(), "the undamaged copy passes");
    let cases: [(Damage, &str); 5] = [
        (&|b| b.truncate(b.len() / 2), "malformed MCAP: "),
        (&|b| b.truncate(b.len() - 1), "malformed MCAP: "),
        (&|b| b.extend_from_slice(b"garbage"), "malformed MCAP: "),
        (&|b| b[1000] ^= 1, "malformed MCAP: Data section CRC failed"),
        (
            &|b| {
                let n = b.len() / 2;
                b[n] ^= 1
            },
            "damaged chunk: its CRC does not match",
        ),
    ];
    for (f, why) in cases {
        let (dir, o) = damaged(f);
        let e = reject(dir.path(), &[o]);
        assert!(
            e.starts_with(&format!("trajectory 0: {RIGID}: {why}")),
            "{e}"
        );
    }
}

#[test]
fn names_leaving_the_root_are_refused() {
    for name in [
        "../../../../etc/shadow",
        "/etc/passwd",
        "datasets/../../x.mcap",
    ] {
        let mut o = rigid();
        o.file = name.into();
        let e = reject(&repo(), &[o]);
        assert!(
            e.starts_with("trajectory 0: file name") && e.contains("refused"),
            "{e}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("datasets")).unwrap();
    symlink(repo().join(RIGID), dir.path().join("datasets/out.mcap")).unwrap();
    symlink("/etc/passwd", dir.path().join("datasets/passwd")).unwrap();
    for name in ["datasets/out.mcap", "datasets/passwd"] {
        let mut o = rigid();
        o.file = name.into();
        let e = reject(dir.path(), &[o]);
        assert!(e.contains("outside the dataset root"), "{e}");
    }
    // A symlink that stays inside the root is followed.
    let (dir, mut o) = damaged(|_| {});
    symlink(dir.path().join(RIGID), dir.path().join("link.mcap")).unwrap();
    o.file = "link.mcap".into();
    assert!(check(dir.path(), &[o]).is_ok());
}

#[test]
fn only_regular_files_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    let ok = std::process::Command::new("mkfifo")
        .arg(&path)
        .status()
        .unwrap();
    assert!(ok.success());
    std::fs::create_dir(dir.path().join("d.mcap")).unwrap();
    let t = Instant::now();
    for (name, kind) in [("x.mcap", "(a FIFO)"), ("d.mcap", "(a directory)")] {
        let mut o = rigid();
        o.file = name.into();
        let e = reject(dir.path(), &[o]);
        assert!(e.ends_with(&format!("not a regular file {kind}")), "{e}");
    }
    assert!(t.elapsed() < Duration::from_secs(5));
}

#[test]
fn missing_files_mean_provenance_not_checked() {
    let mut gone = rigid();
    gone.file = "datasets/none.mcap".into();
    let missing = Ok(Provenance::Missing {
        files: vec!["datasets/none.mcap".into()],
    });
    assert_eq!(check(&repo(), &[gone.clone()]), missing);
    assert_eq!(check(&repo(), &[rigid(), gone.clone()]), missing);
    let mut bad = rigid();
    bad.kind = "human".into();
    assert!(check(&repo(), &[gone.clone(), bad]).is_err());
    let root = repo().join("no-such-root");
    let all = Ok(Provenance::Missing {
        files: vec![RIGID.into()],
    });
    assert_eq!(check(&root, &[rigid()]), all);
}

#[test]
fn the_first_failure_in_certificate_order_is_reported() {
    let mut all: Vec<Own> = CERTS.iter().flat_map(|c| shipped(c)).collect();
    for (i, o) in all.iter_mut().enumerate() {
        o.id = 10 + i as u64;
    }
    for bad in [[1, 3], [0, 4], [2, 3]] {
        let mut owns = all.clone();
        for i in bad {
            owns[i].kind = "human".into();
        }
        for _ in 0..3 {
            let e = reject(&repo(), &owns);
            assert!(
                e.starts_with(&format!("trajectory {}: ", 10 + bad[0])),
                "{e}"
            );
        }
    }
}

#[test]
fn a_hash_mismatch_does_not_reveal_the_hash() {
    let mut o = rigid();
    o.sha256 = "0".repeat(64);
    assert_eq!(
        reject(&repo(), &[o]),
        format!("trajectory 0: the SHA-256 of {RIGID} does not match the certificate")
    );
}
