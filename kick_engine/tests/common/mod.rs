//! Shared test helpers.
#![allow(dead_code)]

use kick_engine::model::RobotModel;

/// The project's model with the right ankle of the 2021 thesis-era URDF (origin pitch 1.54833
/// instead of 1.5708), the model the reference numbers of kick_engine.md §9 were computed on.
pub fn model_2021() -> RobotModel {
    let fixed = r#"<origin xyz="-0.0691 0 -0.026" rpy="0 1.5708 -1.5708"/>"#;
    let text = kick_engine::model::DEFAULT_URDF;
    assert_eq!(
        text.matches(fixed).count(),
        1,
        "RAnkleRoll origin not found in the URDF"
    );
    RobotModel::from_urdf_str(&text.replace(
        fixed,
        r#"<origin xyz="-0.0691 0 -0.026" rpy="0 1.54833 -1.5708"/>"#,
    ))
    .unwrap()
}

pub fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[track_caller]
pub fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert!(
        close(a, b, tol),
        "{what}: got {a:?}, expected {b:?} (tol {tol})"
    );
}
