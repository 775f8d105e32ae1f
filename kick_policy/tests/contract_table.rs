//! The runtime's observation layout is the contract table, docs/observations.toml, which the Python
//! env (jax_env/tests/test_observations.py) and the config check (orchestrator) test against too.

use kick_policy::observation::{
    Component, ANGULAR_VELOCITY_SCALE, CLEATS, FOOT_ANGULAR_VELOCITY_SCALE,
    FOOT_LINEAR_VELOCITY_SCALE, PRESSURE_CUTOFF_HZ, PRESSURE_SCALE, STATES,
};

fn table() -> toml::Table {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/observations.toml");
    std::fs::read_to_string(path).unwrap().parse().unwrap()
}

#[test]
fn components_states_scales_and_cleats_are_the_table() {
    let t = table();
    assert_eq!(t["version"].as_integer(), Some(1));
    let components: Vec<(String, usize)> = t["component"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["size"].as_integer().unwrap() as usize,
            )
        })
        .collect();
    let ours: Vec<(String, usize)> = Component::ALL
        .iter()
        .map(|c| (c.name().to_string(), c.size()))
        .collect();
    assert_eq!(ours, components);

    let states = t["states"].as_table().unwrap();
    let table_states: Vec<(String, Vec<String>)> = states
        .iter()
        .map(|(name, comps)| {
            let comps = comps.as_array().unwrap();
            let comps = comps.iter().map(|c| c.as_str().unwrap().to_string());
            (name.clone(), comps.collect())
        })
        .collect();
    let ours: Vec<(String, Vec<String>)> = STATES
        .iter()
        .map(|(name, comps)| {
            let comps = comps.iter().map(|c| c.name().to_string());
            (name.to_string(), comps.collect())
        })
        .collect();
    // toml::Table sorts its keys; the order is checked by the Python test, the contents here.
    let mut a = ours.clone();
    let mut b = table_states.clone();
    a.sort();
    b.sort();
    assert_eq!(a, b);

    let s = t["scales"].as_table().unwrap();
    let f = |k: &str| s[k].as_float().unwrap();
    assert_eq!(f("angular_velocity"), ANGULAR_VELOCITY_SCALE);
    assert_eq!(f("foot_linear_velocity"), FOOT_LINEAR_VELOCITY_SCALE);
    assert!((f("foot_angular_velocity") - FOOT_ANGULAR_VELOCITY_SCALE).abs() < 1e-12);
    assert_eq!(f("pressure"), PRESSURE_SCALE);
    assert_eq!(f("pressure_cutoff_hz"), PRESSURE_CUTOFF_HZ);

    let cleats: Vec<&str> = t["cleats"]["order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    assert_eq!(cleats, CLEATS);
}
