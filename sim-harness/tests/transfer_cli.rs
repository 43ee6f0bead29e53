//! `sim-harness transfer`: the table, the files, the exit codes, and `--conditions` errors
//! that name the key.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-harness"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("sim-harness-transfer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn a_small_matrix_writes_its_table_json_and_png() {
    let rows = tmp("rows.toml");
    std::fs::write(
        &rows,
        "[[condition]]\nname = \"nominal\"\nmin_no_fall = 1.0\nmin_speed_mps = 0.05\n\n[[condition]]\nname = \"ideal servo\"\nservo = \"ideal\"\nin_target = false\n",
    )
    .unwrap();
    let (json, png, md) = (tmp("m.json"), tmp("m.png"), tmp("m.md"));
    let out = bin()
        .args([
            "transfer",
            "--standing",
            "--seeds",
            "2",
            "--seconds",
            "0.5",
            "--conditions",
        ])
        .arg(&rows)
        .arg("--out")
        .arg(&json)
        .arg("--png")
        .arg(&png)
        .arg("--md")
        .arg(&md)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    // Standing for 0.5 s: no fall, but far from the nominal row's 0.05 m/s: exit code 1.
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("| nominal | 2/2 | 2/2 |"), "{stdout}");
    assert!(stdout.contains("**missed**"), "{stdout}");
    assert!(
        stdout.contains("| ideal servo | 2/2 |") && stdout.contains("(reported)"),
        "{stdout}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["rows"].as_array().unwrap().len(), 2);
    assert_eq!(v["seeds"], serde_json::json!([0, 1]));
    assert_eq!(v["rows"][1]["condition"]["servo"], "ideal");
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    assert!(
        std::fs::read_to_string(&md)
            .unwrap()
            .starts_with("| condition |")
    );
}

#[test]
fn conditions_errors_name_the_key_with_exit_code_2() {
    let cases = [
        ("[[condition]]\nname = \"x\"\nbacklash = 2.0\n", "backlash"),
        (
            "[[condition]]\nname = \"x\"\nsupply_v = \"high\"\n",
            "supply_v",
        ),
        (
            "[[condition]]\nname = \"hot\"\nsupply_v = 30.0\n",
            "condition `hot`",
        ),
    ];
    for (k, (text, key)) in cases.iter().enumerate() {
        let f = tmp(&format!("bad{k}.toml"));
        std::fs::write(&f, text).unwrap();
        let out = bin()
            .args([
                "transfer",
                "--standing",
                "--seeds",
                "1",
                "--seconds",
                "0.1",
                "--conditions",
            ])
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(key), "{key}: {err}");
    }
}
