//! The names of the timed work of a run's roles: `tracing` spans at TRACE level under the
//! target [`ROLE_SPAN_TARGET`], one per piece of work (an update, a batch, an env step), so a
//! subscriber that times them (`garla train --profile`) can say where a run's time goes.
//! Without such a subscriber they are disabled at their call site and cost nothing.

/// The `tracing` target of every role span.
pub const ROLE_SPAN_TARGET: &str = "garla::role";

/// Opens a role span (TRACE, target [`ROLE_SPAN_TARGET`]) named `$name`; the span's
/// lifetime is the time counted, so hold it for the work (`let _span = role_span!(..)`).
#[macro_export]
macro_rules! role_span {
    ($name:literal) => {
        tracing::trace_span!(target: "garla::role", $name)
    };
}
