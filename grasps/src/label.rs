//! What happened when a grasp candidate was tried: the labels of a label map.

use serde::{Deserialize, Serialize};

/// What happened when a candidate was tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Label {
    /// The grasp held and the task succeeded.
    Success,
    /// The grasp or the task failed.
    Failure,
    /// The arm cannot reach it.
    Unreachable,
    /// Not tried.
    Unlabelled,
}

impl Label {
    /// Every label, in legend order.
    pub const ALL: [Label; 4] = [
        Label::Success,
        Label::Failure,
        Label::Unreachable,
        Label::Unlabelled,
    ];

    /// Its name in a legend.
    pub fn name(self) -> &'static str {
        match self {
            Label::Success => "success",
            Label::Failure => "failure",
            Label::Unreachable => "unreachable",
            Label::Unlabelled => "not tried",
        }
    }
}
