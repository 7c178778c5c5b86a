//! Reports: scoring against truth and the autopilot's own estimate, the replay CSV, plots.
//! - `track`: what a replay keeps for scoring; `clock`: receipt-time ↔ autopilot-time fit.
//! - `score`: RMSE (airborne / whole log), 3-σ coverage, NEES; the summary table.
//! - `csv`: the replay CSV writer (`decimal`: its fast std-identical float formatting); `plot`: SVG figures.
//! - `series`: bounded, decimated time series for the page; `html`: the self-contained report page.
pub mod clock;
pub mod csv;
pub mod decimal;
pub mod html;
pub mod plot;
pub mod score;
pub mod series;
pub mod track;
