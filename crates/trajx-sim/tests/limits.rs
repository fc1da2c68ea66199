//! Bounded work per scenario (issue 22, finding 6): `duration_secs = 1e12` made `sim record`
//! grow by 55 MB/s until memory ran out; it is now refused naming the field.
#![expect(
    clippy::unwrap_used,
    reason = "test code: a failed step should stop the test"
)]

use trajx_sim::{Scenario, SimError};

fn with(field: &str, value: &str) -> Result<Scenario, SimError> {
    let mut text = Scenario::default().to_toml_string().unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{field} =")))
        .unwrap()
        .to_owned();
    text = text.replace(&line, &format!("{field} = {value}"));
    Scenario::from_toml_str(&text)
}

#[test]
fn durations_past_a_day_and_tiny_steps_are_refused_naming_the_field() {
    for (field, value) in [
        ("duration_secs", "1e12"),
        ("duration_secs", "86400.5"),
        ("duration_secs", "nan"),
        ("step_secs", "1e-300"),
    ] {
        let e = with(field, value).unwrap_err();
        assert!(
            matches!(&e, SimError::InvalidScenario { field: f, .. } if *f == field),
            "{field} = {value}: {e}"
        );
    }
    assert!(with("duration_secs", "86400").is_ok());
    assert!(with("step_secs", "0.0001").is_ok());
}
