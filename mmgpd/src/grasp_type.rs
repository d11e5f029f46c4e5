//! The five grasp types of the seed's §3.3.2 (Figure 3.2), in its T1–T5 order: each sets the
//! hand's operating mode and the palm's stand-off from the candidate point.

use std::fmt;
use std::str::FromStr;

use garla_envs::adaptive_hand::HandMode;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The palm stand-off of an encompassing (power) grip, metres (the seed's d_e, §3.3.2).
pub const D_ENCOMPASSING: f64 = 0.019;
/// The palm stand-off of a fingertip (precision) grip, metres (the seed's d_f, §3.3.2).
pub const D_FINGERTIP: f64 = 0.0822;

/// Which links close on the object first, set by the palm's distance (§3.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grip {
    /// The proximal links touch first and the fingers wrap round (power).
    Encompassing,
    /// The distal links grip the object (precision, and the pincher).
    Fingertip,
}

impl Grip {
    /// The palm's stand-off `d` of this grip, metres.
    pub fn stand_off(self) -> f64 {
        match self {
            Grip::Encompassing => D_ENCOMPASSING,
            Grip::Fingertip => D_FINGERTIP,
        }
    }
}

/// A grasp type: an operating mode and a grip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspType {
    /// T1: wide mode, encompassing grip.
    WidePower,
    /// T2: wide mode, fingertip grip.
    WidePrecision,
    /// T3: basic mode, encompassing grip.
    BasicPower,
    /// T4: basic mode, fingertip grip.
    BasicPrecision,
    /// T5: pincher mode, fingertip grip (the seed's sentence on d is cut after d_f; garla reads
    /// the pincher as a fingertip grip at d_f, which `envs`' hand tests show holding a 2 cm
    /// cube).
    Pincher,
}

impl GraspType {
    /// Every type, in the seed's order (the detector's logit pairs follow it).
    pub const ALL: [GraspType; 5] = [
        GraspType::WidePower,
        GraspType::WidePrecision,
        GraspType::BasicPower,
        GraspType::BasicPrecision,
        GraspType::Pincher,
    ];

    /// The type's index in [`GraspType::ALL`].
    pub fn index(self) -> usize {
        GraspType::ALL
            .iter()
            .position(|&t| t == self)
            .expect("every type is in ALL")
    }

    /// The hand's operating mode.
    pub fn mode(self) -> HandMode {
        match self {
            GraspType::WidePower | GraspType::WidePrecision => HandMode::Wide,
            GraspType::BasicPower | GraspType::BasicPrecision => HandMode::Basic,
            GraspType::Pincher => HandMode::Pincher,
        }
    }

    /// The grip the palm's distance makes.
    pub fn grip(self) -> Grip {
        match self {
            GraspType::WidePower | GraspType::BasicPower => Grip::Encompassing,
            _ => Grip::Fingertip,
        }
    }

    /// The palm centre for candidate point `c` and approach direction `approach` (unit):
    /// `p = c − o·d` (§3.3.2).
    pub fn palm_position(self, c: &Vector3<f64>, approach: &Vector3<f64>) -> Vector3<f64> {
        c - approach * self.grip().stand_off()
    }

    /// The type's name in configs and reports.
    pub fn name(self) -> &'static str {
        match self {
            GraspType::WidePower => "wide_power",
            GraspType::WidePrecision => "wide_precision",
            GraspType::BasicPower => "basic_power",
            GraspType::BasicPrecision => "basic_precision",
            GraspType::Pincher => "pincher",
        }
    }
}

impl fmt::Display for GraspType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A grasp type's name that is none of the five.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown grasp type `{0}`: the types are wide_power, wide_precision, basic_power, \
     basic_precision and pincher"
)]
pub struct UnknownGraspType(pub String);

impl FromStr for GraspType {
    type Err = UnknownGraspType;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        GraspType::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| UnknownGraspType(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stand_off_of_each_type_computed_by_hand_for_one_candidate() {
        // A candidate at c = (0.10, −0.02, 0.05) approaching along o = (0, 0.6, −0.8):
        // p = c − o·d with d_e = 0.019 (power) and d_f = 0.0822 (the rest).
        let c = Vector3::new(0.10, -0.02, 0.05);
        let o = Vector3::new(0.0, 0.6, -0.8);
        let power = Vector3::new(0.10, -0.02 - 0.6 * 0.019, 0.05 + 0.8 * 0.019);
        let fingertip = Vector3::new(0.10, -0.02 - 0.6 * 0.0822, 0.05 + 0.8 * 0.0822);
        for t in GraspType::ALL {
            let expected = match t {
                GraspType::WidePower | GraspType::BasicPower => power,
                _ => fingertip,
            };
            let p = t.palm_position(&c, &o);
            assert!((p - expected).norm() < 1e-12, "{t}: {p} vs {expected}");
            assert!(
                ((c - p).norm() - t.grip().stand_off()).abs() < 1e-12,
                "{t}: the palm is d from c"
            );
        }
        // By hand: y = −0.02 − 0.0114, z = 0.05 + 0.0152.
        assert!((power - Vector3::new(0.10, -0.0314, 0.0652)).norm() < 1e-12);
    }

    #[test]
    fn types_keep_the_seeds_order_modes_and_names() {
        let modes: Vec<HandMode> = GraspType::ALL.iter().map(|t| t.mode()).collect();
        assert_eq!(
            modes,
            [
                HandMode::Wide,
                HandMode::Wide,
                HandMode::Basic,
                HandMode::Basic,
                HandMode::Pincher
            ]
        );
        for (i, t) in GraspType::ALL.into_iter().enumerate() {
            assert_eq!(t.index(), i);
            assert_eq!(t.name().parse::<GraspType>(), Ok(t));
        }
        let err = "power".parse::<GraspType>().unwrap_err().to_string();
        assert!(
            err.contains("`power`") && err.contains("basic_precision"),
            "{err}"
        );
    }
}
