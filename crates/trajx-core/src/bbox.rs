use serde::{Deserialize, Serialize};

use crate::CoreError;

/// An axis-aligned box in image pixels: `x` right, `y` down, min corner top-left.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    /// Left edge, pixels.
    pub x_min_px: f64,
    /// Top edge, pixels.
    pub y_min_px: f64,
    /// Right edge, pixels.
    pub x_max_px: f64,
    /// Bottom edge, pixels.
    pub y_max_px: f64,
}

impl BBox {
    /// A box from its corners.
    ///
    /// # Errors
    /// [`CoreError::NotFinite`] for NaN or infinite edges, [`CoreError::DegenerateBox`] when
    /// `x_max <= x_min` or `y_max <= y_min`.
    pub fn new(
        x_min_px: f64,
        y_min_px: f64,
        x_max_px: f64,
        y_max_px: f64,
    ) -> Result<Self, CoreError> {
        for (field, value) in [
            ("x_min_px", x_min_px),
            ("y_min_px", y_min_px),
            ("x_max_px", x_max_px),
            ("y_max_px", y_max_px),
        ] {
            if !value.is_finite() {
                return Err(CoreError::NotFinite { field, value });
            }
        }
        if x_max_px <= x_min_px || y_max_px <= y_min_px {
            return Err(CoreError::DegenerateBox {
                x_min: x_min_px,
                y_min: y_min_px,
                x_max: x_max_px,
                y_max: y_max_px,
            });
        }
        Ok(Self {
            x_min_px,
            y_min_px,
            x_max_px,
            y_max_px,
        })
    }

    /// A box from its centre and full size (the OTVision / YOLO `x, y, w, h` layout).
    ///
    /// # Errors
    /// As [`BBox::new`].
    pub fn from_centre_size(
        cx_px: f64,
        cy_px: f64,
        w_px: f64,
        h_px: f64,
    ) -> Result<Self, CoreError> {
        Self::new(
            cx_px - w_px / 2.0,
            cy_px - h_px / 2.0,
            cx_px + w_px / 2.0,
            cy_px + h_px / 2.0,
        )
    }

    /// Width in pixels.
    #[must_use]
    pub fn width_px(&self) -> f64 {
        self.x_max_px - self.x_min_px
    }

    /// Height in pixels.
    #[must_use]
    pub fn height_px(&self) -> f64 {
        self.y_max_px - self.y_min_px
    }

    /// Area in square pixels.
    #[must_use]
    pub fn area_px2(&self) -> f64 {
        self.width_px() * self.height_px()
    }

    /// Centre `[x, y]` in pixels.
    #[must_use]
    pub fn centre_px(&self) -> [f64; 2] {
        [
            (self.x_min_px + self.x_max_px) / 2.0,
            (self.y_min_px + self.y_max_px) / 2.0,
        ]
    }

    /// Centre of the lower edge `[x, y]` in pixels: the uncorrected footpoint of a vehicle
    /// (paper III-B).
    #[must_use]
    pub fn bottom_centre_px(&self) -> [f64; 2] {
        [(self.x_min_px + self.x_max_px) / 2.0, self.y_max_px]
    }

    /// Area of the intersection with `other`, square pixels (0 when disjoint).
    #[must_use]
    pub fn intersection_px2(&self, other: &Self) -> f64 {
        let w = self.x_max_px.min(other.x_max_px) - self.x_min_px.max(other.x_min_px);
        let h = self.y_max_px.min(other.y_max_px) - self.y_min_px.max(other.y_min_px);
        if w <= 0.0 || h <= 0.0 { 0.0 } else { w * h }
    }

    /// Intersection over union in `[0, 1]`.
    #[must_use]
    pub fn iou(&self, other: &Self) -> f64 {
        let inter = self.intersection_px2(other);
        if inter <= 0.0 {
            return 0.0;
        }
        let union = self.area_px2() + other.area_px2() - inter;
        if union <= 0.0 { 0.0 } else { inter / union }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn rejects_degenerate_and_nan() {
        assert!(matches!(
            BBox::new(1.0, 0.0, 1.0, 2.0),
            Err(CoreError::DegenerateBox { .. })
        ));
        assert!(matches!(
            BBox::new(f64::NAN, 0.0, 1.0, 2.0),
            Err(CoreError::NotFinite {
                field: "x_min_px",
                ..
            })
        ));
    }

    fn arb_box() -> impl Strategy<Value = BBox> {
        (-1e3..1e3f64, -1e3..1e3f64, 0.1..500.0f64, 0.1..500.0f64)
            .prop_map(|(x, y, w, h)| BBox::new(x, y, x + w, y + h).unwrap())
    }

    proptest! {
        #[test]
        fn iou_is_symmetric_and_bounded(a in arb_box(), b in arb_box()) {
            let ab = a.iou(&b);
            prop_assert!((ab - b.iou(&a)).abs() < 1e-12);
            prop_assert!((0.0..=1.0 + 1e-12).contains(&ab));
            prop_assert!((a.iou(&a) - 1.0).abs() < 1e-12);
        }
    }
}
