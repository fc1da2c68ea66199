//! A plane polygon with an even-odd point test: the region of interest of a camera (image
//! pixels), used by the detector and by the pipeline for detections from remote detectors.

/// A polygon in the plane (image pixels for a region of interest).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<[f64; 2]>,
}

impl Polygon {
    /// A polygon from its vertices (closed implicitly; the caller checks there are >= 3).
    #[must_use]
    pub fn new(vertices: Vec<[f64; 2]>) -> Self {
        Self { vertices }
    }

    /// Even-odd point-in-polygon test (crossing number with a half-open edge rule, so a point
    /// is counted once where two edges meet; points exactly on an edge may fall either side).
    #[must_use]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let n = self.vertices.len();
        let mut inside = false;
        let mut j = n.wrapping_sub(1);
        for i in 0..n {
            let [xi, yi] = self.vertices[i];
            let [xj, yj] = self.vertices[j];
            if (yi > p[1]) != (yj > p[1]) {
                let x_cross = xi + (p[1] - yi) * (xj - xi) / (yj - yi);
                if p[0] < x_cross {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_odd_inside_and_outside() {
        let square = Polygon::new(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]);
        assert!(square.contains([5.0, 5.0]));
        assert!(!square.contains([15.0, 5.0]));
        assert!(!square.contains([5.0, -1.0]));
        // a concave "U": the notch is outside
        let u = Polygon::new(vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [7.0, 10.0],
            [7.0, 3.0],
            [3.0, 3.0],
            [3.0, 10.0],
            [0.0, 10.0],
        ]);
        assert!(u.contains([1.0, 8.0]));
        assert!(!u.contains([5.0, 8.0]));
    }
}
