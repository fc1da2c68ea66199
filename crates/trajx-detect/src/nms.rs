//! Greedy non-maximum suppression and the region-of-interest polygon.

use crate::config::NmsMode;
use crate::decode::Candidate;

/// Intersection over union of two `[x_min, y_min, x_max, y_max]` boxes (0 for empty ones).
#[must_use]
pub fn iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let w = a[2].min(b[2]) - a[0].max(b[0]);
    let h = a[3].min(b[3]) - a[1].max(b[1]);
    if !(w > 0.0 && h > 0.0) {
        return 0.0;
    }
    let inter = w * h;
    let area = |r: &[f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Greedy NMS: candidates are taken by descending score (ties keep decoder order); one is kept
/// unless a kept box (of the same class, in [`NmsMode::ClassAware`]) overlaps it with IoU above
/// `iou_threshold`. At most `max_candidates` enter, at most `max_keep` leave, best first.
#[must_use]
pub fn nms(
    mut candidates: Vec<Candidate>,
    iou_threshold: f64,
    mode: NmsMode,
    max_candidates: usize,
    max_keep: usize,
) -> Vec<Candidate> {
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    candidates.truncate(max_candidates);
    let mut kept: Vec<Candidate> = Vec::new();
    for c in candidates {
        if kept.len() >= max_keep {
            break;
        }
        let suppressed = kept.iter().any(|k| {
            (mode == NmsMode::ClassAgnostic || k.class_id == c.class_id)
                && iou(&k.box_px, &c.box_px) > iou_threshold
        });
        if !suppressed {
            kept.push(c);
        }
    }
    kept
}

/// The region-of-interest polygon (it lives in trajx-geometry, shared with the pipeline).
pub use trajx_geometry::Polygon;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cand(b: [f64; 4], score: f64, class_id: usize) -> Candidate {
        Candidate {
            box_px: b,
            score,
            class_id,
        }
    }

    #[test]
    fn class_aware_keeps_overlapping_boxes_of_other_classes() {
        let c = vec![
            cand([0.0, 0.0, 10.0, 10.0], 0.9, 2),
            cand([1.0, 0.0, 11.0, 10.0], 0.8, 2),
            cand([0.0, 1.0, 10.0, 11.0], 0.7, 7),
        ];
        let aware = nms(c.clone(), 0.45, NmsMode::ClassAware, 100, 100);
        assert_eq!(aware.iter().map(|k| k.class_id).collect::<Vec<_>>(), [2, 7]);
        let agnostic = nms(c, 0.45, NmsMode::ClassAgnostic, 100, 100);
        assert_eq!(agnostic.len(), 1);
        assert!((agnostic[0].score - 0.9).abs() < 1e-12);
    }

    #[test]
    fn concave_polygon() {
        // A "U": the notch between the arms is outside.
        let u = Polygon::new(vec![
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 3.0],
            [2.0, 3.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ]);
        assert!(u.contains([0.5, 2.0]));
        assert!(u.contains([2.5, 2.0]));
        assert!(!u.contains([1.5, 2.0]));
        assert!(u.contains([1.5, 0.5]));
        assert!(!u.contains([4.0, 0.5]));
    }

    fn arb_cands() -> impl Strategy<Value = Vec<Candidate>> {
        proptest::collection::vec(
            (
                0.0..100.0f64,
                0.0..100.0f64,
                1.0..50.0f64,
                1.0..50.0f64,
                0.0..1.0f64,
                0..3usize,
            ),
            0..40,
        )
        .prop_map(|v| {
            v.into_iter()
                .map(|(x, y, w, h, s, c)| cand([x, y, x + w, y + h], s, c))
                .collect()
        })
    }

    proptest! {
        /// NMS laws: output is sorted by score, a subset of the input, and no two kept boxes of
        /// one class overlap above the threshold; a box that overlaps no better box survives.
        #[test]
        fn nms_laws(c in arb_cands(), thr in 0.1..0.9f64) {
            let kept = nms(c.clone(), thr, NmsMode::ClassAware, 1000, 1000);
            for w in kept.windows(2) {
                prop_assert!(w[0].score >= w[1].score);
            }
            for (i, a) in kept.iter().enumerate() {
                prop_assert!(c.contains(a));
                for b in &kept[i + 1..] {
                    prop_assert!(a.class_id != b.class_id || iou(&a.box_px, &b.box_px) <= thr);
                }
            }
            for x in &c {
                let dominated = c.iter().any(|y| y.class_id == x.class_id && y.score > x.score
                    && iou(&x.box_px, &y.box_px) > thr);
                if !dominated {
                    prop_assert!(kept.contains(x));
                }
            }
        }

        /// Any point of a convex quadrilateral's diagonal interior is inside it; far points
        /// are not.
        #[test]
        fn polygon_contains_interior(x in 0.0..100.0f64, y in 0.0..50.0f64, t in 0.01..0.99f64) {
            let quad = Polygon::new(vec![[x, y], [x + 40.0, y], [x + 60.0, y + 30.0], [x - 10.0, y + 30.0]]);
            let p = [x + t * 60.0, y + t * 30.0];
            prop_assert!(quad.contains(p));
            prop_assert!(!quad.contains([x + 200.0, y + 15.0]));
        }
    }
}
