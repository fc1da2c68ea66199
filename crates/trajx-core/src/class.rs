use serde::{Deserialize, Serialize};

/// The road-user classes trajx-rs keeps (paper III-B: car, bus, truck, motorcycle).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ObjectClass {
    /// Passenger car, van, SUV.
    Car,
    /// Bus or coach.
    Bus,
    /// Truck, lorry, semi-trailer.
    Truck,
    /// Motorcycle.
    Motorcycle,
    /// Anything else, or not (yet) known.
    #[default]
    Unknown,
}

impl ObjectClass {
    /// All classes, in a fixed order (useful for per-class tables and votes).
    pub const ALL: [Self; 5] = [
        Self::Car,
        Self::Bus,
        Self::Truck,
        Self::Motorcycle,
        Self::Unknown,
    ];

    /// Typical dimensions `[length_m, width_m, height_m]` of the class, used wherever a sensor
    /// gives none: the radar's missing sizes, the camera footpoint's length-to-width ratio,
    /// the nominal vehicle length of the heading check and the boxes drawn in Foxglove. The
    /// values are the published class dimensions gathered in the design notes
    /// (`shared/design/SENSOR-MODELS.md`, "Class dims"): car 4.5 x 1.8 x 1.5 m, motorcycle
    /// 2.1 x 0.8 x 1.3 m, bus and truck 12.0 x 2.55 m (a rigid truck or a city bus; a
    /// semi-trailer is 16.5 m) and 3.2 m high; unknown as a car.
    #[must_use]
    pub const fn nominal_dimensions_m(self) -> [f64; 3] {
        match self {
            Self::Car | Self::Unknown => [4.5, 1.8, 1.5],
            Self::Bus | Self::Truck => [12.0, 2.55, 3.2],
            Self::Motorcycle => [2.1, 0.8, 1.3],
        }
    }

    /// `[length_m, width_m]` of [`ObjectClass::nominal_dimensions_m`].
    #[must_use]
    pub const fn nominal_footprint_m(self) -> [f64; 2] {
        let [l, w, _] = self.nominal_dimensions_m();
        [l, w]
    }

    /// Maps a COCO class index (0-based, 80-class list) to our class: 2 car, 3 motorcycle,
    /// 5 bus, 7 truck; everything else is [`ObjectClass::Unknown`].
    #[must_use]
    pub const fn from_coco_id(id: usize) -> Self {
        match id {
            2 => Self::Car,
            3 => Self::Motorcycle,
            5 => Self::Bus,
            7 => Self::Truck,
            _ => Self::Unknown,
        }
    }

    /// Maps a class name (COCO or ours, case-insensitive) to our class.
    #[must_use]
    pub fn from_name(name: &str) -> Self {
        match name.trim().to_ascii_lowercase().as_str() {
            "car" => Self::Car,
            "bus" => Self::Bus,
            "truck" => Self::Truck,
            "motorcycle" | "motorbike" => Self::Motorcycle,
            _ => Self::Unknown,
        }
    }

    /// The lower-case name, as serialised.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Car => "car",
            Self::Bus => "bus",
            Self::Truck => "truck",
            Self::Motorcycle => "motorcycle",
            Self::Unknown => "unknown",
        }
    }

    /// Index into [`ObjectClass::ALL`].
    #[must_use]
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// The weighted votes behind a trajectory's class, one per class: trajx-track's finalisation
/// adds each camera detection's score to its class and each radar class guess's
/// `radar_class_weight` times its existence probability (so a vote of 1 is worth one camera
/// detection of score 1), and the class with the most votes wins ([`ObjectClass::Unknown`]
/// only when nothing else has any). All zero when nothing voted (and for trajectories that do
/// not come from a tracker, such as simulated ground truth).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ClassVotes {
    /// Votes for [`ObjectClass::Car`].
    pub car: f64,
    /// Votes for [`ObjectClass::Bus`].
    pub bus: f64,
    /// Votes for [`ObjectClass::Truck`].
    pub truck: f64,
    /// Votes for [`ObjectClass::Motorcycle`].
    pub motorcycle: f64,
    /// Votes for [`ObjectClass::Unknown`].
    pub unknown: f64,
}

impl ClassVotes {
    /// From votes indexed as [`ObjectClass::ALL`].
    #[must_use]
    pub const fn from_array(votes: [f64; 5]) -> Self {
        let [car, bus, truck, motorcycle, unknown] = votes;
        Self {
            car,
            bus,
            truck,
            motorcycle,
            unknown,
        }
    }

    /// The votes indexed as [`ObjectClass::ALL`].
    #[must_use]
    pub const fn to_array(self) -> [f64; 5] {
        [
            self.car,
            self.bus,
            self.truck,
            self.motorcycle,
            self.unknown,
        ]
    }

    /// The votes for `class`.
    #[must_use]
    pub const fn get(self, class: ObjectClass) -> f64 {
        self.to_array()[class.index()]
    }

    /// The sum over all classes.
    #[must_use]
    pub fn total(self) -> f64 {
        self.to_array().iter().sum()
    }

    /// The share of `class` in the total, `[0, 1]`; `None` when nothing voted.
    #[must_use]
    pub fn share(self, class: ObjectClass) -> Option<f64> {
        let total = self.total();
        (total > 0.0).then(|| self.get(class) / total)
    }
}

impl std::fmt::Display for ObjectClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for c in ObjectClass::ALL {
            assert_eq!(ObjectClass::from_name(c.name()), c);
            assert_eq!(ObjectClass::ALL[c.index()], c);
        }
        assert_eq!(ObjectClass::from_name("Motorbike"), ObjectClass::Motorcycle);
        assert_eq!(ObjectClass::from_coco_id(0), ObjectClass::Unknown);
        let v = ClassVotes::from_array([3.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(v.to_array(), [3.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(v.get(ObjectClass::Truck), 1.0);
        assert_eq!(v.share(ObjectClass::Car), Some(0.75));
        assert_eq!(ClassVotes::default().share(ObjectClass::Car), None);
    }
}
