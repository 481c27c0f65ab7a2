//! `ramm export onnx`: the shipped student as ONNX, run in tract (an independent ONNX
//! implementation), must give `ramm-core`'s f32 actions and recurrent state step after step.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::weights::Blob;
use ramm_host::onnx;
use ramm_testkit::{max_abs_diff, worse};
use tract_onnx::prelude::*;

#[test]
fn exported_student_runs_in_tract_like_ramm_core() {
    let spec = &NAV_STUDENT_CPU;
    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU).unwrap();
    let model = onnx::export(spec, &blob).unwrap();
    let plan = tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(model))
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let want = onnx::check_data(spec, &blob, 8).unwrap();
    let hn = spec.hidden;
    let (mut h, mut c) = (vec![0.0f32; hn], vec![0.0f32; hn]);
    let (mut worst_a, mut worst_state) = (0.0f32, 0.0f32);
    for k in 0..8 {
        let obs: Vec<f32> = serde_json::from_value(want["obs"][k].clone()).unwrap();
        let inputs = tvec![
            tract_ndarray::Array2::from_shape_vec((1, obs.len()), obs)
                .unwrap()
                .into_tensor()
                .into(),
            tract_ndarray::Array3::from_shape_vec((1, 1, hn), h.clone())
                .unwrap()
                .into_tensor()
                .into(),
            tract_ndarray::Array3::from_shape_vec((1, 1, hn), c.clone())
                .unwrap()
                .into_tensor()
                .into(),
        ];
        let out = plan.run(inputs).unwrap();
        let action = out[0].to_plain_array_view::<f32>().unwrap();
        h = out[1].to_plain_array_view::<f32>().unwrap().iter().copied().collect();
        c = out[2].to_plain_array_view::<f32>().unwrap().iter().copied().collect();
        let a_ref: Vec<f32> = serde_json::from_value(want["action"][k].clone()).unwrap();
        let h_ref: Vec<f32> = serde_json::from_value(want["h"][k].clone()).unwrap();
        let c_ref: Vec<f32> = serde_json::from_value(want["c"][k].clone()).unwrap();
        assert_eq!(action.len(), spec.actions);
        worst_a = worse(worst_a, max_abs_diff(action.iter().zip(&a_ref)));
        worst_state =
            worse(worst_state, max_abs_diff(h.iter().zip(&h_ref).chain(c.iter().zip(&c_ref))));
    }
    println!("tract vs ramm-core over 8 steps: action {worst_a:.2e}, state {worst_state:.2e}");
    // Different summation orders and exp/tanh implementations: agreement to f32 rounding.
    assert!(worst_a < 1e-4, "action differs by {worst_a}");
    assert!(worst_state < 1e-4, "state differs by {worst_state}");
}
