use serde::{Deserialize, Serialize};

use crate::{BBox, Cov2, ObjectClass, SensorId, Timestamp};

/// One object found by the detector in one camera frame, in the original image's pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraDetection {
    /// Capture time of the frame.
    pub t: Timestamp,
    /// The camera.
    pub sensor: SensorId,
    /// The box, in distorted (as recorded) image pixels unless the source undistorted the frame.
    pub bbox: BBox,
    /// The detector's class.
    pub class: ObjectClass,
    /// Detector confidence in `[0, 1]`.
    pub score: f64,
}

/// The point of a vehicle's outline that a radar reports its position at.
///
/// ARS548 reports one of eight (corners and edge midpoints); other radars report the centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferencePoint {
    /// Geometric centre of the footprint.
    #[default]
    Centre,
    /// Front edge, middle (the track reference point of trajx-rs).
    FrontCentre,
    /// Front left corner.
    FrontLeft,
    /// Front right corner.
    FrontRight,
    /// Rear edge, middle.
    RearCentre,
    /// Rear left corner.
    RearLeft,
    /// Rear right corner.
    RearRight,
    /// Left edge, middle.
    LeftCentre,
    /// Right edge, middle.
    RightCentre,
}

impl ReferencePoint {
    /// Offset of this point from the footprint centre in the vehicle's own frame
    /// (`x` forward, `y` left), as fractions of `(length, width)`: e.g. front-left is `(0.5, 0.5)`.
    #[must_use]
    pub const fn offset_fraction(self) -> [f64; 2] {
        match self {
            Self::Centre => [0.0, 0.0],
            Self::FrontCentre => [0.5, 0.0],
            Self::FrontLeft => [0.5, 0.5],
            Self::FrontRight => [0.5, -0.5],
            Self::RearCentre => [-0.5, 0.0],
            Self::RearLeft => [-0.5, 0.5],
            Self::RearRight => [-0.5, -0.5],
            Self::LeftCentre => [0.0, 0.5],
            Self::RightCentre => [0.0, -0.5],
        }
    }
}

/// One object of a radar's object list, as the radar reported it, in the radar's own frame
/// (`x` along the boresight, `y` left, `z` up) before the mount pose is applied.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadarObject {
    /// Measurement time (the sensor's timestamp if it sends one, else receipt time).
    pub t: Timestamp,
    /// The radar.
    pub sensor: SensorId,
    /// The radar's own object id (reused by the radar after an object is lost).
    pub object_id: u32,
    /// Position `[x, y]` of `reference_point`, metres.
    pub position_m: [f64; 2],
    /// Covariance of `position_m`, m^2.
    pub position_cov: Cov2,
    /// Velocity over ground `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Covariance of `velocity_mps`, (m/s)^2.
    pub velocity_cov: Cov2,
    /// Acceleration `[ax, ay]`, m/s^2, when reported.
    pub acceleration_mps2: Option<[f64; 2]>,
    /// Heading of the object, radians, counter-clockwise from `x`, when reported.
    pub heading_rad: Option<f64>,
    /// Object length, metres, when reported.
    pub length_m: Option<f64>,
    /// Object width, metres, when reported.
    pub width_m: Option<f64>,
    /// Object height, metres, when reported.
    pub height_m: Option<f64>,
    /// Which point of the object `position_m` refers to.
    pub reference_point: ReferencePoint,
    /// The radar's class guess.
    pub class: ObjectClass,
    /// Existence probability in `[0, 1]`, when reported.
    pub existence_probability: Option<f64>,
}

/// A camera detection mapped onto the road plane: what the tracker consumes from a camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraMeasurement {
    /// The detection it came from (box, class, score, time).
    pub detection: CameraDetection,
    /// Lower front centre of the vehicle in the tracker frame `[x, y]`, metres.
    pub position_m: [f64; 2],
    /// Covariance of `position_m` propagated from pixel noise, m^2.
    pub position_cov: Cov2,
    /// Width of the vehicle on the road estimated from the box, metres.
    pub width_m: Option<f64>,
}

/// A radar object in the tracker frame with its reference point moved to the track reference
/// point (front centre) where the radar's length and heading allow it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadarMeasurement {
    /// The object it came from, in the radar's own frame, untouched.
    pub object: RadarObject,
    /// Front centre of the vehicle in the tracker frame `[x, y]`, metres.
    pub position_m: [f64; 2],
    /// Covariance of `position_m`, m^2.
    pub position_cov: Cov2,
    /// Velocity in the tracker frame `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Covariance of `velocity_mps`, (m/s)^2.
    pub velocity_cov: Cov2,
}

/// Anything the tracker consumes, ordered by its own timestamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Measurement {
    /// From a camera.
    Camera(CameraMeasurement),
    /// From a radar.
    Radar(RadarMeasurement),
}

impl Measurement {
    /// The measurement's own time.
    #[must_use]
    pub fn t(&self) -> Timestamp {
        match self {
            Self::Camera(c) => c.detection.t,
            Self::Radar(r) => r.object.t,
        }
    }

    /// The sensor it came from.
    #[must_use]
    pub fn sensor(&self) -> SensorId {
        match self {
            Self::Camera(c) => c.detection.sensor,
            Self::Radar(r) => r.object.sensor,
        }
    }

    /// Position in the tracker frame, metres.
    #[must_use]
    pub fn position_m(&self) -> [f64; 2] {
        match self {
            Self::Camera(c) => c.position_m,
            Self::Radar(r) => r.position_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_points_are_distinct_and_on_the_outline() {
        let all = [
            ReferencePoint::Centre,
            ReferencePoint::FrontCentre,
            ReferencePoint::FrontLeft,
            ReferencePoint::FrontRight,
            ReferencePoint::RearCentre,
            ReferencePoint::RearLeft,
            ReferencePoint::RearRight,
            ReferencePoint::LeftCentre,
            ReferencePoint::RightCentre,
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a.offset_fraction(), b.offset_fraction());
            }
            let [x, y] = a.offset_fraction();
            assert!(x.abs() <= 0.5 && y.abs() <= 0.5);
        }
    }

    #[test]
    fn measurement_json_is_tagged() {
        let det = CameraDetection {
            t: Timestamp::from_nanos(7),
            sensor: SensorId(1),
            bbox: BBox::new(0.0, 0.0, 2.0, 2.0).unwrap(),
            class: ObjectClass::Car,
            score: 0.9,
        };
        let m = Measurement::Camera(CameraMeasurement {
            detection: det,
            position_m: [50.0, 1.0],
            position_cov: [[0.25, 0.0], [0.0, 0.01]],
            width_m: Some(1.8),
        });
        let json = serde_json::to_string(&m).unwrap();
        assert!(json.starts_with(r#"{"kind":"camera""#), "{json}");
        let back: Measurement = serde_json::from_str(&json).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.t(), Timestamp::from_nanos(7));
    }
}
