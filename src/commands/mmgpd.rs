//! `garla mmgpd`: chapter 3's commands (the dataset, training, the tables, the held-out check,
//! the clutter runs, the pictures), each parsing its options into a `garla-studies` call and
//! printing the result.

use garla_mmgpd::Overrides;
use garla_studies::mmgpd;

use super::mmgpd_options::CommittedDetector;
pub use super::mmgpd_options::MmgpdCommand;

/// Runs one `garla mmgpd` subcommand.
pub fn run(command: MmgpdCommand) -> anyhow::Result<()> {
    match command {
        MmgpdCommand::Dataset { config, json } => {
            let config = mmgpd::load_config(config.as_deref())?;
            let (_, report) = mmgpd::dataset(&config)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", mmgpd::report_text(&report));
            }
        }
        MmgpdCommand::Pictures {
            config,
            out,
            width,
            height,
        } => {
            let config = mmgpd::load_config(config.as_deref())?;
            let panels = mmgpd::pictures::pictures(&config, &out, width, height)?;
            println!("{}", serde_json::to_string(&panels)?);
        }
        MmgpdCommand::Train {
            config,
            architecture,
            split,
            seed,
            epochs,
            cached_only,
            csv,
            checkpoint,
            save,
        } => {
            let config = mmgpd::load_config(config.as_deref())?.overridden(Overrides {
                architecture,
                split,
                seed,
                epochs,
                ..Overrides::default()
            })?;
            let report = mmgpd::train_detector(
                &config,
                cached_only,
                csv.as_deref(),
                checkpoint.as_deref(),
                save.as_deref(),
            )?;
            println!("{}", serde_json::to_string(&report)?);
        }
        MmgpdCommand::Calibrate {
            on: CommittedDetector { config, detector },
            split,
            seed,
            out,
            json,
        } => {
            let config = mmgpd::load_config(config.as_deref())?.overridden(Overrides {
                split,
                seed,
                ..Overrides::default()
            })?;
            let calibration = mmgpd::calibrate::calibrate(&config, &detector, &out)?;
            if json {
                println!("{}", serde_json::to_string(&calibration)?);
            } else {
                print!("{}", mmgpd::calibrate::calibration_text(&calibration));
            }
        }
        MmgpdCommand::Latency {
            config,
            detector,
            objects,
            repeats,
            json,
        } => {
            let config = mmgpd::load_config(config.as_deref())?;
            let report = mmgpd::latency::latency(&config, detector.as_deref(), objects, repeats)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", mmgpd::latency::latency_text(&report));
            }
        }
        MmgpdCommand::Figures {
            train,
            held_out,
            clutter,
            out_dir,
        } => {
            for path in mmgpd::figures::figures(&train, &held_out, &clutter, &out_dir)? {
                println!("{}", path.display());
            }
        }
        MmgpdCommand::HeldOut {
            on: CommittedDetector { config, detector },
            objects,
            view_pairs,
        } => {
            let config = mmgpd::load_config(config.as_deref())?;
            let report = mmgpd::held_out::held_out(&config, &detector, objects, view_pairs)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        MmgpdCommand::Clutter {
            config,
            piles,
            systems,
            detector,
            objects,
            cached_only,
            out,
            json,
        } => {
            let config = mmgpd::load_config(config.as_deref())?.overridden(Overrides {
                piles,
                systems,
                detector,
                objects,
                ..Overrides::default()
            })?;
            let report = mmgpd::clutter::clutter(&config, cached_only, out.as_deref())?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&mmgpd::clutter::summary(&report))?
                );
            } else {
                print!("{}", mmgpd::clutter::clutter_text(&report));
            }
        }
        MmgpdCommand::Tables { dir, epochs, json } => {
            let tables = mmgpd::tables::tables(&dir, epochs)?;
            if json {
                println!("{}", serde_json::to_string(&tables)?);
            } else {
                print!("{}", mmgpd::tables::tables_text(&tables));
            }
        }
    }
    Ok(())
}
