//! The standalone binary: its fixed options and its configuration file.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spectele-haptic"))
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("spectele-bin-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn builtin_simulation_writes_the_stats_json() {
    let dir = temp_dir("builtin");
    let json = dir.join("s.json");
    let log = dir.join("run.log");
    let out = bin()
        .args(["--duration", "0.3", "--quiet", "--stats-json"])
        .arg(&json)
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["period_us"], 1000.0);
    assert_eq!(v["ticks"], 300);
    assert!(v["overruns"].is_u64());
    assert!(v["realtime"].is_boolean());
    for key in ["wake_latency_us", "compute_us"] {
        for q in ["p50", "p99", "p999", "max"] {
            assert!(v[key][q].as_f64().unwrap() >= 0.0, "{key}.{q}");
        }
        assert!(v[key]["p50"].as_f64() <= v[key]["max"].as_f64());
    }
    let hist = dir.join("h.json");
    let out = bin()
        .args(["--duration", "0.1", "--quiet", "--histogram-json"])
        .arg(&hist)
        .output()
        .unwrap();
    assert!(out.status.success());
    let h: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&hist).unwrap()).unwrap();
    let total: f64 = h["wake_latency_us"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[1].as_f64().unwrap())
        .sum();
    assert_eq!(total, 100.0);
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("300 ticks"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn configured_files_are_loaded_and_bad_configs_refused() {
    let dir = temp_dir("config");
    let grasps = dir.join("grasps.json");
    let path = dir.join("path.json");
    std::fs::write(
        &grasps,
        r#"{"poses": [[1,0,0,0.1, 0,1,0,0, 0,0,1,0.2, 0,0,0,1]], "scores": [1.0]}"#,
    )
    .unwrap();
    std::fs::write(
        &path,
        r#"{"poses": [[1,0,0,0, 0,1,0,0, 0,0,1,0.3, 0,0,0,1], [1,0,0,0, 0,1,0,0, 0,0,1,0.1, 0,0,0,1]]}"#,
    )
    .unwrap();
    let cfg = dir.join("loop.toml");
    std::fs::write(
        &cfg,
        format!(
            "priority = 0\nlock_memory = false\nperiod_us = 2000\ngrasps = {:?}\npath = {:?}\n",
            grasps.display().to_string(),
            path.display().to_string()
        ),
    )
    .unwrap();
    let json = dir.join("s.json");
    let out = bin()
        .arg("--config")
        .arg(&cfg)
        .args(["--duration", "0.2", "--quiet", "--stats-json"])
        .arg(&json)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("loaded grasps") && err.contains("loaded path"),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["period_us"], 2000.0);
    assert_eq!(v["ticks"], 100);
    assert_eq!(v["realtime"], false);

    std::fs::write(&cfg, "period_us = \"fast\"\n").unwrap();
    let out = bin()
        .arg("--config")
        .arg(&cfg)
        .args(["--duration", "0.1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("period_us"));
    let out = bin().args(["--duration", "-1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}
