//! Integration tests of the armctl library: one test binary, one link step.

mod bad_input;
mod chain;
mod chain_sim;
mod controller;
mod convergence;
mod energy;
mod estimation;
mod lugre;
mod realtime;
mod scenario_input;
mod simulation;
mod stiff;
mod validators;
