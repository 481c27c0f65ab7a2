//! `ramm-host`: the deployment path on the host — the simulated HSR behind the HAL's sim
//! backend, the paper's evaluation protocol, weight export (ONNX) and int8 quantisation, and the
//! file handling they share (policy blobs with their manifests, atomic writes, input checks).
//!
//! | module | owns |
//! |---|---|
//! | [`hal_sim`] | both tasks as the HAL's `SimWorld`; a student of either through `ControlLoop → Cycle → SimBackend` |
//! | [`eval`] | rollouts per β, stratified-bootstrap intervals, IQM, CVaR-20, summaries and figures |
//! | [`quantize`] | the int8 student: calibration, error report |
//! | [`onnx`] | the student as an ONNX model |
//! | [`policy_file`] | the one policy loader: blob + manifest read as a pair, checked, architecture looked up |
//! | [`blob_file`], [`input`], [`atomic`] | reading blobs and manifests, classifying inputs, writing files atomically |

pub mod atomic;
pub mod blob_file;
pub mod eval;
pub mod hal_sim;
pub mod input;
pub mod onnx;
pub mod policy_file;
pub mod quantize;
