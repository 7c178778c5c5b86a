//! Inertial navigation: frames and rotations, the WGS-84 earth, and strapdown mechanization.
//! - `rotation`: skew matrices, rotation vectors ↔ quaternions, Euler 3-2-1 at the edges.
//! - `earth`: WGS-84 radii of curvature, normal gravity, earth and transport rates.
//! - `euler`: the lecture notes' equations of motion (body u,v,w; p,q,r; Euler kinematics) and
//!   navigation equations — a reference path checked against the quaternion mechanization.
//! - `mechanization`: the strapdown INS (quaternion attitude with coning, velocity with
//!   sculling, geodetic position) that the filter propagates.
//! - `wmm`: the World Magnetic Model (declination, inclination, field in NED).
pub mod earth;
pub mod euler;
pub mod mechanization;
pub mod rotation;
pub mod wmm;
