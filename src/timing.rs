//! Wall-clock timing of pipeline stages, for the reports of the bake, the renderers and the
//! CLI: one helper so that every reported duration is measured the same way.

use std::time::Instant;

/// Seconds elapsed since `start`, as the `*_s` fields of reports give them.
pub fn seconds_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64()
}
