//! What a run leaves behind for people: `metrics.csv`, `objects.csv`, TensorBoard event files and
//! PNG plots.
mod crc32c;
mod font;
pub mod metrics_csv;
pub mod object_rates;
pub mod plot;
pub mod tfevents;

pub use metrics_csv::{MetricsCsv, MetricsCsvError, read_metrics_csv, roll_back};
pub use object_rates::{ObjectCounts, ObjectCsv, ObjectTally};
pub use plot::{Series, write_line_plot};
pub use tfevents::EventWriter;
