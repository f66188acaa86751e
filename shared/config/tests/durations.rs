//! Command-line durations and budgets from hostile text: never a panic, and what is taken
//! is within range (so that `Duration::from_secs_f64` and every wait built on it are sound).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use proptest::prelude::*;

/// Text a user or a script might pass: any float's spelling, huge exponents, signs, junk.
fn duration_text() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        (-400i32..400).prop_map(|e| format!("1e{e}")),
        any::<i64>().prop_map(|v| v.to_string()),
        "[ -~]{0,16}",
        Just("nan".to_string()),
        Just("-inf".to_string()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]
    #[test]
    fn any_duration_text_is_refused_or_in_range(text in duration_text()) {
        if let Ok(d) = config::parse_seconds(&text) {
            prop_assert!(d >= std::time::Duration::from_millis(1));
            prop_assert!(d.as_secs_f64() <= config::MAX_FLAG_SECONDS);
        }
        if let Ok(ms) = config::parse_budget_ms(&text) {
            prop_assert!((1..=config::MAX_BUDGET_MS).contains(&ms));
        }
    }
}
