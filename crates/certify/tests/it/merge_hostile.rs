//! `merge` on partial certificates stating hostile shard numbers (issue 18: a count a file
//! states is checked before memory is allocated for it; no index or count can panic).

use playsafe_certify::{
    merge, options_key, CertifyError, CertifyOptions, PartialCertificate, Shard, Survey,
    PARTIAL_FORMAT,
};

use crate::common::scenario;

fn partial(index: usize, count: usize) -> PartialCertificate {
    let s = scenario("point-mass");
    PartialCertificate {
        format: PARTIAL_FORMAT.into(),
        scenario: s.name.clone(),
        scenario_sha256: playsafe_certify::format::sha256_hex(s.source_text.as_bytes()),
        options: options_key(&CertifyOptions::default()),
        survey: Survey {
            files: Vec::new(),
            shard: Some(Shard { index, count }),
            offered: 0,
            empty: 0,
            tubes: Vec::new(),
            rejected: Vec::new(),
        },
    }
}

fn run(partials: &[PartialCertificate]) -> Result<Survey, CertifyError> {
    let names: Vec<String> = (0..partials.len()).map(|i| format!("p{i}.json")).collect();
    merge(
        &scenario("point-mass"),
        &CertifyOptions::default(),
        partials,
        &names,
    )
}

#[test]
fn a_huge_stated_shard_count_is_missing_shards_not_an_allocation() {
    for count in [usize::MAX, 1 << 60, 1_000_000_000_000] {
        let e = run(&[partial(0, count)]).unwrap_err().to_string();
        let first = format!("missing shard(s) 1/{count}, 2/{count},");
        assert!(e.contains(&first) && e.contains("in all"), "{e}");
    }
}

#[test]
fn an_index_at_or_past_the_count_and_a_zero_count_are_refused() {
    let e = run(&[partial(5, 1)]).unwrap_err().to_string();
    assert!(
        e.contains("p0.json") && e.contains("I must be below N"),
        "{e}"
    );
    let e = run(&[partial(0, 0)]).unwrap_err().to_string();
    assert!(e.contains("I must be below N"), "{e}");
    let e = run(&[partial(0, 2), partial(7, 2)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("p1.json") && e.contains("shard 7/2"), "{e}");
    // Two honest shards of nothing merge.
    assert!(run(&[partial(0, 2), partial(1, 2)]).is_ok());
}
