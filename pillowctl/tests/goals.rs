//! Goal files: TOML and JSON, and the errors that name the file and the field.

use pillowctl::goals::{GoalFormat, load, parse, to_toml};
use std::f64::consts::FRAC_PI_2;

fn tmp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pillowctl-goals-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn toml_goals_parse_in_metres_and_degrees() {
    let text = r#"
[[goal]]
x_m = 0.30
y_m = -0.10
theta_deg = 30

[[goal]]
x_m = 0.25
y_m = 0.1
theta_deg = 0   # integers are numbers too
"#;
    let goals = parse(text, GoalFormat::Toml).unwrap();
    assert_eq!(goals.len(), 2);
    assert!((goals[0].x_m - 0.30).abs() < 1e-12);
    assert!((goals[0].y_m + 0.10).abs() < 1e-12);
    assert!((goals[0].theta_rad - 30f64.to_radians()).abs() < 1e-12);
    assert_eq!(goals[1].theta_rad, 0.0);
}

#[test]
fn json_goals_parse_the_same() {
    let text = r#"{"goal": [{"x_m": 0.3, "y_m": -0.1, "theta_deg": 30}, {"x_m": 0.25, "y_m": 0.1, "theta_deg": 0}]}"#;
    let json = parse(text, GoalFormat::Json).unwrap();
    let toml = parse(&to_toml(&json), GoalFormat::Toml).unwrap();
    assert_eq!(json.len(), 2);
    for (a, b) in json.iter().zip(&toml) {
        assert!((a.x_m - b.x_m).abs() < 1e-4 && (a.y_m - b.y_m).abs() < 1e-4);
        assert!((a.theta_rad - b.theta_rad).abs() < 1e-3);
    }
}

#[test]
fn angles_wrap_to_a_half_turn() {
    let g = parse(
        r#"{"goal": [{"x_m": 0.3, "y_m": 0, "theta_deg": 170}]}"#,
        GoalFormat::Json,
    )
    .unwrap();
    assert!((g[0].theta_rad - (-10f64).to_radians()).abs() < 1e-12);
    assert!(g[0].theta_rad.abs() <= FRAC_PI_2);
}

#[test]
fn errors_name_the_field() {
    let cases: &[(&str, GoalFormat, &str)] = &[
        (
            "[[goal]]\nx_m = 0.3\ntheta_deg = 0\n",
            GoalFormat::Toml,
            "goal[0].y_m: missing",
        ),
        (
            "[[goal]]\nx_m = 0.3\ny_m = 0\ntheta_deg = 0\n[[goal]]\nx_m = 0.3\ny_m = \"left\"\ntheta_deg = 0\n",
            GoalFormat::Toml,
            "goal[1].y_m",
        ),
        (
            "[[goal]]\nx_m = 0.3\ny_m = 0\ntheta_deg = 0\ntheta_rad = 1\n",
            GoalFormat::Toml,
            "goal[0].theta_rad: unknown field",
        ),
        ("[[goals]]\nx_m = 0.3\n", GoalFormat::Toml, "unknown key `goals`"),
        ("", GoalFormat::Toml, "no goals"),
        (r#"{"goal": []}"#, GoalFormat::Json, "no goals"),
        (r#"{"goal": {"x_m": 1}}"#, GoalFormat::Json, "must be a list"),
        (r#"{"goal": [1]}"#, GoalFormat::Json, "goal[0] must be a table"),
        (r#"[1, 2]"#, GoalFormat::Json, "top level"),
        (
            r#"{"goal": [{"x_m": 300, "y_m": 0, "theta_deg": 0}]}"#,
            GoalFormat::Json,
            "goal[0].x_m",
        ),
        (
            r#"{"goal": [{"x_m": 0.3, "y_m": null, "theta_deg": 0}]}"#,
            GoalFormat::Json,
            "goal[0].y_m",
        ),
        ("x_m = [", GoalFormat::Toml, "not valid TOML"),
        ("{\"goal\": [", GoalFormat::Json, "not valid JSON"),
    ];
    for (text, format, want) in cases {
        let e = parse(text, *format).unwrap_err();
        assert!(e.contains(want), "{text:?}: {e:?} does not mention {want:?}");
    }
    let many = (0..17)
        .map(|i| format!("[[goal]]\nx_m = 0.3\ny_m = {}\ntheta_deg = 0\n", i as f64 * 0.01))
        .collect::<String>();
    assert!(parse(&many, GoalFormat::Toml).unwrap_err().contains("at most 16"));
}

#[test]
fn files_are_read_by_extension_and_errors_name_the_file() {
    let good = tmp("g.json", r#"{"goal": [{"x_m": 0.3, "y_m": 0, "theta_deg": 0}]}"#);
    assert_eq!(load(&good).unwrap().len(), 1);
    let toml_text_as_json = tmp("h.json", "[[goal]]\nx_m = 0.3\ny_m = 0\ntheta_deg = 0\n");
    let e = format!("{:#}", load(&toml_text_as_json).unwrap_err());
    assert!(e.contains("h.json") && e.contains("not valid JSON"), "{e}");
    let bad = tmp("b.toml", "[[goal]]\nx_m = 0.3\ny_m = 0\n");
    let e = format!("{:#}", load(&bad).unwrap_err());
    assert!(
        e.contains("b.toml") && e.contains("goal[0].theta_deg: missing"),
        "{e}"
    );
    let e = format!("{:#}", load(&tmp("g.yaml", "goal: []")).unwrap_err());
    assert!(e.contains("g.yaml") && e.contains("*.toml or *.json"), "{e}");
    let e = format!(
        "{:#}",
        load(std::path::Path::new("/nonexistent/goals.toml")).unwrap_err()
    );
    assert!(e.contains("/nonexistent/goals.toml"), "{e}");
}
