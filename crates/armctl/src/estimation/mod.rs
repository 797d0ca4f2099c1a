//! State estimation from sampled positions.

mod asmo;
mod momentum;

pub use asmo::{Asmo, AsmoParameters, JointObserver, ObserverForm};
pub use momentum::MomentumObserver;
