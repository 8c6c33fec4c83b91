//! What a run leaves behind for people: `metrics.csv`, TensorBoard event files and PNG plots.
mod crc32c;
mod font;
pub mod metrics_csv;
pub mod plot;
pub mod tfevents;

pub use metrics_csv::{MetricsCsv, MetricsCsvError, read_metrics_csv, roll_back};
pub use plot::{Series, write_line_plot};
pub use tfevents::EventWriter;
