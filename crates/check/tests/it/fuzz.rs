//! Random bytes and random JSON trees (and random edits of a real certificate) never make the
//! checker panic.
use playsafe_check::{check_str, CheckOptions, Verdict};
use proptest::prelude::*;
use serde_json::Value;

fn json_tree() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<f64>()
            .prop_map(|x| serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)),
        any::<i64>().prop_map(|x| Value::Number(x.into())),
        "[a-z_]{0,8}".prop_map(Value::String),
    ];
    leaf.prop_recursive(4, 64, 8, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::btree_map(
                prop_oneof![
                    Just("format".to_string()),
                    Just("scenario".to_string()),
                    Just("trajectories".to_string()),
                    Just("coverage".to_string()),
                    "[a-z_]{1,8}"
                ],
                inner,
                0..6
            )
            .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

fn cert() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../certificates/rigid-object.cert.json");
        std::fs::read_to_string(p).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let s = String::from_utf8_lossy(&bytes);
        let _ = check_str(&s, &CheckOptions::default());
    }

    #[test]
    fn random_json_never_panics(v in json_tree()) {
        let _ = check_str(&v.to_string(), &CheckOptions::default());
    }

    #[test]
    fn random_edits_of_a_certificate_never_panic(pos in 0usize..1_000_000, len in 0usize..40, junk in "[-0-9eE.,:\\[\\]{}\" a-z]{0,12}") {
        let text = cert();
        let mut a = (pos % text.len()).min(text.len());
        while !text.is_char_boundary(a) { a -= 1; }
        let mut b = (a + len).min(text.len());
        while !text.is_char_boundary(b) { b -= 1; }
        let edited = format!("{}{}{}", &text[..a], junk, &text[b..]);
        let v = check_str(&edited, &CheckOptions::default());
        if edited == text {
            prop_assert!(matches!(v, Verdict::Valid(_)));
        }
    }
}
