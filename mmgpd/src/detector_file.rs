//! A trained detector on disk (issue 25 items 6–7): `garla mmgpd train --save` writes the
//! network at the epoch the validation part chose, with the shape it was built with and the
//! crop it reads, so that a decision (`crate::decide`) crops and scores the way it was
//! trained. Layout: a magic line, the header's length, the header (JSON), burn's record bytes.

use std::path::Path;

use burn::tensor::Device;
use garla_atog::pointconv::GroupingPlan;
use garla_atog::{BranchConfig, CropConfig};
use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::calibration::Calibration;
use crate::detector::{Architecture, Detector, TYPES};

const MAGIC: &[u8] = b"garla-mmgpd-detector\n";
const FORMAT: u32 = 1;

#[derive(Serialize, Deserialize)]
struct Header {
    format: u32,
    architecture: Architecture,
    types: usize,
    branch: BranchConfig,
    crop: CropConfig,
}

/// A detector with the shape and the crop it was trained with.
#[derive(Debug, Clone)]
pub struct TrainedDetector {
    /// The network (on the CPU device, for inference).
    pub net: Detector,
    /// Its shape (the grouping plan of a crop follows `branch.layers`).
    pub branch: BranchConfig,
    /// The crop it reads round a candidate.
    pub crop: CropConfig,
    /// A per-type scaling of its probabilities (`clutter.calibration`; none by default, as
    /// the seed).
    pub calibration: Option<Calibration>,
}

impl TrainedDetector {
    /// A freshly initialised detector of `architecture` and `branch`'s shape: what the
    /// latency benchmark times when no trained file is given (the time does not depend on
    /// the weights).
    pub fn untrained(
        architecture: Architecture,
        branch: &BranchConfig,
        crop: &CropConfig,
    ) -> Result<Self, MmgpdError> {
        Ok(TrainedDetector {
            net: Detector::new(architecture, branch, &Device::flex())?,
            branch: branch.clone(),
            crop: *crop,
            calibration: None,
        })
    }

    /// Each plan's five success probabilities, scaled where a calibration is set.
    pub fn probabilities(&self, plans: &[&GroupingPlan], device: &Device) -> Vec<[f32; TYPES]> {
        let raw = self.net.probabilities(plans, device);
        match &self.calibration {
            Some(c) => raw.into_iter().map(|p| c.apply(p)).collect(),
            None => raw,
        }
    }

    /// Writes the detector to `path` whole (its folder created).
    pub fn save(&self, path: &Path) -> Result<(), MmgpdError> {
        let fail = |problem: String| MmgpdError::File {
            path: path.to_path_buf(),
            problem,
        };
        let header = serde_json::to_vec(&Header {
            format: FORMAT,
            architecture: self.net.architecture(),
            types: TYPES,
            branch: self.branch.clone(),
            crop: self.crop,
        })
        .expect("configs serialise");
        let weights = self.net.record_bytes().map_err(fail)?;
        garla_support::framed_file::write_framed(path, MAGIC, &header, &weights).map_err(fail)
    }

    /// Reads a detector [`TrainedDetector::save`] wrote; a file of another kind, layout or
    /// type count is an error naming it.
    pub fn load(path: &Path) -> Result<Self, MmgpdError> {
        let fail = |problem: String| MmgpdError::File {
            path: path.to_path_buf(),
            problem,
        };
        let bytes = std::fs::read(path).map_err(|e| {
            fail(format!(
                "cannot be read ({e}); train one with `garla mmgpd train --save FILE`"
            ))
        })?;
        let (header, weights) = garla_support::framed_file::split_framed(
            &bytes,
            MAGIC,
            "a garla MMGPD detector (written by `garla mmgpd train --save`)",
        )
        .map_err(fail)?;
        let header: Header = serde_json::from_slice(header)
            .map_err(|e| fail(format!("has an unreadable header: {e}")))?;
        if header.format != FORMAT {
            return Err(fail(format!(
                "has layout {}, this build reads {FORMAT}; train it again",
                header.format
            )));
        }
        if header.types != TYPES {
            return Err(fail(format!(
                "scores {} grasp types, this build's detector scores {TYPES}; train it again",
                header.types
            )));
        }
        let device = Device::flex();
        let net = Detector::new(header.architecture, &header.branch, &device)?
            .with_record_bytes(weights)
            .map_err(|problem| fail(format!("{problem}; train it again")))?;
        Ok(TrainedDetector {
            net,
            branch: header.branch,
            crop: header.crop,
            calibration: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crop() -> Vec<[f32; 3]> {
        (0..256)
            .map(|i| {
                let t = i as f32 / 256.0;
                [0.03 * t.sin(), 0.02 * (7.0 * t).cos(), 0.05 * t]
            })
            .collect()
    }

    #[test]
    fn a_saved_detector_reads_back_with_the_same_scores() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.bin");
        let branch = BranchConfig::default();
        let crop_config = CropConfig::default();
        let saved =
            TrainedDetector::untrained(Architecture::Separate, &branch, &crop_config).unwrap();
        saved.save(&path).unwrap();
        let loaded = TrainedDetector::load(&path).unwrap();
        assert_eq!(loaded.net.architecture(), Architecture::Separate);
        assert_eq!(loaded.crop, crop_config);
        let plan = GroupingPlan::new(&crop(), &branch.layers).unwrap();
        let device = Device::flex();
        assert_eq!(
            loaded.net.probabilities(&[&plan], &device),
            saved.net.probabilities(&[&plan], &device)
        );
    }

    #[test]
    fn another_file_or_type_count_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = TrainedDetector::load(&dir.path().join("none.bin"))
            .unwrap_err()
            .to_string();
        assert!(
            missing.contains("none.bin") && missing.contains("--save"),
            "{missing}"
        );
        let other = dir.path().join("other.bin");
        std::fs::write(&other, b"PK\x03\x04 a zip").unwrap();
        let err = TrainedDetector::load(&other).unwrap_err().to_string();
        assert!(err.contains("not a garla MMGPD detector"), "{err}");
        // A detector of four types: the header says so.
        let path = dir.path().join("four.bin");
        let saved = TrainedDetector::untrained(
            Architecture::Combined,
            &BranchConfig::default(),
            &CropConfig::default(),
        )
        .unwrap();
        saved.save(&path).unwrap();
        let mut edited = std::fs::read(&path).unwrap();
        let at = edited.windows(9).position(|w| w == b"\"types\":5").unwrap();
        edited[at + 8] = b'4';
        std::fs::write(&path, &edited).unwrap();
        let err = TrainedDetector::load(&path).unwrap_err().to_string();
        assert!(err.contains("scores 4 grasp types"), "{err}");
    }
}
