//! nanotele-lab: the experiments of the design procedure (Fig. 9) on top of `nanotele-core`,
//! and everything that writes files or draws.
//!
//! Layers, bottom to top (a module uses only the ones before it):
//!
//! | module | what |
//! | --- | --- |
//! | [`output`], [`table`] | atomic CSV/JSON/model writers; the numeric CSV reader |
//! | [`environments`], [`record`] | environments whose data is a file (the curve table); indices of a recorded pair |
//! | [`figure`] | one figure type (plotters, embedded DejaVu, PNG + SVG) |
//! | [`experiment`] | force curve, data collection, datasets, recordings, training and evaluation, Fig. 10 |
//! | [`report`] | the run figures and the HTML report |
//! | [`demo`] | the whole Fig. 9 pipeline |

pub mod demo;
pub mod environments;
pub mod experiment;
pub mod figure;
pub mod output;
pub mod record;
pub mod report;
pub mod sweep;
pub mod table;
