//! pfrac-sweep: campaigns. A campaign file ([`campaign`]) expands into jobs ([`job`]) whose
//! identity is a content hash; the [`store`] (SQLite) keeps them, their results and tip series,
//! with its opening, Slurm and reclassification SQL in `store/open.rs`, `store/slurm.rs` and `store/reclassify.rs`; the
//! [`runner`] runs them concurrently and survives being killed; [`query`], [`diagram`] and
//! [`wavelength`] read the results back (the table, Fig. 4, Fig. 2); [`reclassify`] classifies
//! them again from the stored tip series; [`slurm`] runs them as Slurm job arrays; [`refine`]
//! places a refining campaign's next wave inside its class boundaries. No clap, no plotting:
//! those are the CLI's.

#![forbid(unsafe_code)]

pub mod campaign;
pub mod diagram;
pub mod job;
pub mod query;
pub mod reclassify;
pub mod refine;
pub mod runner;
pub mod slurm;
pub mod store;
pub mod wavelength;

pub use campaign::{Axis, Campaign, CampaignError, Refine};
pub use diagram::{DiagramPoint, Panel, PhaseDiagram, PointClass, Resolution};
pub use job::{expand, Expansion, Job, JobKey};
pub use runner::{Event, Runner, RunnerConfig, Split, Summary};
pub use store::{
    checkpoint_dir, Counts, JobStatus, Owner, QueryRow, RefineRow, Registration, Store, StoreError,
    Unfinished,
};
pub use wavelength::{LineFit, Series, WavePoint, WavelengthCurves, PAPER_ALPHA};
