//! `flockd report`: one recorded flight (simulated or real) as a self-contained HTML page
//! with PNG and SVG figures.
//!
//! Contract:
//! - [`read_recording`] streams the MCAP file once (bounded memory: every series is a
//!   [`series::BoundedSeries`], lists are capped) into a [`ReportModel`]; a corrupt file is
//!   an error naming the file and the byte offset, a torn tail is noted in the model.
//! - [`build::ReportBuilder`] is the pure part: decoded messages in, the model out.
//! - [`figures`] draws the model (plotters, the styling of `flocking::plots`), [`html`]
//!   writes the page, [`write_report`] puts both into a directory without overwriting
//!   (unless forced) and without deleting anything.
//!
//! The page: a header (config, duration, drones, outcome counts, collisions, minimum
//! separation, flockd version, recording format), the paper's Fig. 4 flock metrics over
//! the flight with its phases shaded, tracking error per drone with a max/RMS table, link
//! statistics per drone and per radio, solver sweeps and planner time per period, a phase
//! and failsafe timeline per drone, and the log.

pub mod build;
mod error;
pub mod figures;
pub mod html;
pub mod model;
mod read;
pub mod series;
mod write;

pub use error::ReportError;
pub use model::ReportModel;
pub use read::read_recording;
pub use write::{default_out_dir, report_files, write_report, INDEX};
