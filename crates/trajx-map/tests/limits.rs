//! Bounded work per input (issue 22, finding 6): OpenDRIVE nesting depth and element count
//! have limits that are typed errors, never a stack overflow or an unbounded allocation.

use trajx_map::{MapError, parse_str};

fn nested(depth: usize) -> String {
    let mut s =
        String::from("<?xml version=\"1.0\"?><OpenDRIVE><header revMajor=\"1\" revMinor=\"6\"/>");
    for _ in 0..depth {
        s.push_str("<userData>");
    }
    for _ in 0..depth {
        s.push_str("</userData>");
    }
    s.push_str("</OpenDRIVE>");
    s
}

#[test]
fn five_thousand_levels_are_refused_not_a_stack_overflow() {
    let text = nested(5000);
    assert!(text.len() < 200_000);
    // on a thread with a small stack, as the daemon's workers have
    let r = std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(move || parse_str(&text).map(|_| ()))
        .unwrap()
        .join()
        .unwrap();
    let e = r.unwrap_err();
    assert!(
        matches!(
            e,
            MapError::TooDeep {
                line: 1,
                limit: 256,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("deeper than 256 levels"), "{e}");
}
