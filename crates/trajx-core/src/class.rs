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
    }
}
