//! `garla mmgpd held-out`: the trained detector on singulated objects of the held-out family
//! (shapes it never trained on: cones, hexagonal prisms, mugs, dumbbells, L-blocks), labelled by
//! the dataset's own protocol. It separates the two reasons a detector can fail in clutter: it
//! does not carry over to new shapes (this check), or the clutter and the arm differ from the
//! labelling (the clutter benchmark).

use std::path::Path;

use garla_mmgpd::dataset::{Dataset, build_object};
use garla_mmgpd::detector_file::TrainedDetector;
use garla_mmgpd::objects::held_out_objects;
use garla_mmgpd::train::{DetectorCheck, check_detector};
use garla_mmgpd::{HandGeometry, MmgpdConfig};
use serde::Serialize;

use crate::error::{Result, bail};

/// What `garla mmgpd held-out` prints.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOutReport {
    /// The detector checked.
    pub detector: String,
    /// Held-out objects labelled.
    pub objects: usize,
    /// View pairs per object.
    pub view_pairs: usize,
    /// The detector's figures on them.
    pub check: DetectorCheck,
    /// Wall seconds.
    pub seconds: f64,
}

/// Labels `objects` held-out objects (`view_pairs` each, the dataset's protocol otherwise) and
/// scores `detector` on them.
pub fn held_out(
    config: &MmgpdConfig,
    detector: &Path,
    objects: usize,
    view_pairs: usize,
) -> Result<HeldOutReport> {
    if objects == 0 || view_pairs == 0 {
        bail!("--objects and --view-pairs must be at least 1");
    }
    let started = std::time::Instant::now();
    let net = TrainedDetector::load(detector)?;
    let mut dataset_config = config.dataset.clone();
    dataset_config.view_pairs = view_pairs;
    dataset_config.validate()?;
    let specs = held_out_objects(
        config.clutter.pile.family_size,
        config.clutter.pile.family_seed,
    );
    let specs: Vec<_> = specs.into_iter().take(objects).collect();
    let workers = garla_support::parallel::threads_or_cores(
        (dataset_config.workers > 0).then_some(dataset_config.workers),
    );
    let indexed: Vec<(usize, garla_mmgpd::objects::ObjectSpec)> =
        specs.into_iter().enumerate().collect();
    let built = garla_support::parallel::try_map(
        &indexed,
        workers,
        HandGeometry::measure,
        |geometry, (i, object)| build_object(&dataset_config, geometry, *i, object),
    )?;
    let dataset = Dataset {
        objects: built,
        from_cache: 0,
        differing_pairs: 0,
    };
    let check = check_detector(&net, &dataset, config.train.seed)?;
    Ok(HeldOutReport {
        detector: detector.display().to_string(),
        objects: dataset.objects.len(),
        view_pairs,
        check,
        seconds: started.elapsed().as_secs_f64(),
    })
}
