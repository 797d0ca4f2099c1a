//! State estimation from sampled positions.

mod asmo;

pub use asmo::{Asmo, AsmoParameters, JointObserver, ObserverForm};
