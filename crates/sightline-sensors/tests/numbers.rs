//! The log decoder's number parser (`codec::parse_number`, issue 19) against the standard
//! library's correctly rounded `str::parse::<f64>`: the same double, bit for bit, or the
//! same refusal, for the forms the logs write and for anything else.

use proptest::prelude::*;
use sightline_sensors::codec::{parse_gyro, parse_number, parse_vec3};

/// What the standard library makes of `text`, finite values only (as the logs take them).
fn std_number(text: &str) -> Option<f64> {
    text.parse::<f64>().ok().filter(|x| x.is_finite())
}

fn same(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a.to_bits() == b.to_bits(),
        (None, None) => true,
        _ => false,
    }
}

#[test]
fn the_forms_the_logs_write_and_their_edges() {
    for text in [
        "0.000000",
        "-0.62561",
        "1199.999000",
        "0.425224558",
        "-118.69380000",
        "161.700",
        "9007199254740991",
        "9007199254740993",
        "0.30000000000000004",
        "1234567.123456789012345",
        "12345678.5",
        "-0",
        "-0.0",
        "+5",
        "5.",
        ".5",
        "-.5",
        ".",
        "-",
        "+",
        "",
        " 1",
        "1 ",
        "1..2",
        "1.2.3",
        "1e5",
        "1E-3",
        "inf",
        "NaN",
        "0x10",
        "1_000",
        "١",
        "00000000000000000000000001.5",
        "0.000000000000000000000000000001",
        "1e400",
    ] {
        assert!(
            same(parse_number(text), std_number(text)),
            "{text:?}: ours {:?}, std {:?}",
            parse_number(text),
            std_number(text)
        );
    }
}

#[test]
fn payloads_split_on_any_ascii_white_space() {
    assert_eq!(parse_vec3("1\t-2.5  3.25").ok().map(|v| v.to_array()), Some([1.0, -2.5, 3.25]));
    assert_eq!(parse_vec3(" 1 2 3 ").ok().map(|v| v.to_array()), Some([1.0, 2.0, 3.0]));
    assert!(parse_vec3("1 2").is_err());
    assert!(parse_vec3("1 2 3 4").is_err());
    assert!(parse_vec3("1 2 3x").is_err());
    assert!(parse_vec3("1 2- 3").is_err());
    let (rates, device_t) = parse_gyro("0.1 0.2 0.3 12.000250").expect("a gyro payload");
    assert_eq!((rates.to_array(), device_t), ([0.1, 0.2, 0.3], Some(12.000_25)));
}

/// A decimal as the logs write it, or near it: sign, up to 20 digits, a point anywhere.
fn decimal() -> impl Strategy<Value = String> {
    (prop::option::of(prop::sample::select(vec!['-', '+'])), "[0-9]{0,20}", 0usize..22).prop_map(
        |(sign, digits, point)| {
            let mut s: String = sign.into_iter().collect();
            let point = point.min(digits.len() + 1);
            if point <= digits.len() {
                s.push_str(&digits[..point]);
                s.push('.');
                s.push_str(&digits[point..]);
            } else {
                s.push_str(&digits);
            }
            s
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn decimals_parse_as_std_parses_them(text in decimal()) {
        prop_assert!(same(parse_number(&text), std_number(&text)), "{text:?}");
    }

    #[test]
    fn any_short_text_parses_as_std_parses_it(text in "[-+.0-9eE a-z]{0,12}") {
        prop_assert!(same(parse_number(&text), std_number(&text)), "{text:?}");
    }

    #[test]
    fn values_written_as_the_codec_writes_them_come_back(
        x in -1.0e6f64..1.0e6, decimals in 0usize..12
    ) {
        let text = format!("{x:.decimals$}");
        prop_assert!(same(parse_number(&text), std_number(&text)), "{text:?}");
        let payload = format!("{text} {text}\t{text}");
        let v = parse_vec3(&payload).expect("three numbers");
        let want = std_number(&text).expect("a number");
        prop_assert_eq!(v.to_array().map(f64::to_bits), [want.to_bits(); 3]);
    }
}
