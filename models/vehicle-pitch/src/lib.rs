//! VehiclePitch unit of the class VI truck (issue 4): pitch-plane multibody with
//! suspension, wheels, brakes and Pacejka tyres, exported as an FMI 2.0 CS FMU.
#![forbid(unsafe_code)]

pub mod elements;
pub mod params;
pub mod physics;
pub mod tyre;
