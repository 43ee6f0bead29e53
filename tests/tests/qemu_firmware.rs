//! The controller on a real Cortex-M core: `firmware/qemu-trace` embeds the golden genome
//! binary, steps the controller 200 times in QEMU and prints the bits; they must equal
//! the host's, bit for bit.

use std::process::Command;
use std::time::Duration;

use controller::{BIOLOID_19, BioloidController, Genome, GenomeFile};
use test_support::{locked_version, run_with_timeout, workspace_root};

fn host_trace(g: &Genome) -> Vec<String> {
    let mut c = BioloidController::new(g, &BIOLOID_19).expect("golden genome fits the Bioloid");
    (0..200)
        .map(|_| {
            c.step();
            c.activation()
                .iter()
                .chain(c.outputs())
                .chain(c.targets())
                .map(|x| format!("{:08x}", x.to_bits()))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect()
}

#[test]
fn cortex_m3_in_qemu_computes_the_same_bits_as_the_host() {
    let root = workspace_root();
    let golden = root.join("controller/tests/golden");
    let json = std::fs::read_to_string(golden.join("genome.json")).expect("golden genome.json");
    let g = Genome::from_json(&json).expect("golden genome parses");
    let bin = std::fs::read(golden.join("genome.bin")).expect("golden genome.bin");
    assert_eq!(
        bin,
        GenomeFile::emit(&g),
        "genome.bin is not the binary form of genome.json"
    );

    let fw = root.join("firmware/qemu-trace");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let build = run_with_timeout(
        Command::new(&cargo)
            .args(["build", "--release", "--quiet"])
            .current_dir(&fw)
            .env("CARGO_TARGET_DIR", fw.join("target"))
            .env_remove("RUSTFLAGS"),
        Duration::from_secs(600),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        build.status.success(),
        "building the firmware failed (is the thumbv7m-none-eabi target installed? ./check.sh adds it):\n{}",
        String::from_utf8_lossy(&build.stderr)
    );

    let elf = fw.join("target/thumbv7m-none-eabi/release/qemu-trace");
    let run = run_with_timeout(
        Command::new("qemu-system-arm")
            .args(["-cpu", "cortex-m3", "-machine", "lm3s6965evb", "-nographic"])
            .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
            .arg(&elf),
        Duration::from_secs(120),
    )
    .unwrap_or_else(|e| panic!("{e}\n(qemu-system-arm comes from Debian's qemu-system-arm package; ./check.sh installs it)"));
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "firmware exited with {:?}:\n{stdout}\n{}",
        run.status,
        String::from_utf8_lossy(&run.stderr)
    );
    let lines: Vec<&str> = stdout
        .lines()
        .skip_while(|l| *l != "BEGIN")
        .skip(1)
        .take_while(|l| *l != "END")
        .collect();
    let host = host_trace(&g);
    assert_eq!(lines.len(), 200, "firmware printed:\n{stdout}");
    for (step, (mcu, pc)) in lines.iter().zip(&host).enumerate() {
        assert_eq!(*mcu, pc, "step {}: Cortex-M3 and host differ", step + 1);
    }
    let committed = std::fs::read_to_string(golden.join("trace200.txt")).expect("trace200.txt");
    assert_eq!(
        committed.lines().collect::<Vec<_>>(),
        lines,
        "golden vectors differ"
    );
    println!("200 steps x 31 values: Cortex-M3 (QEMU lm3s6965evb) == x86-64 host, bit for bit");
}

#[test]
fn firmware_and_workspace_lock_the_same_libm() {
    // The bits depend on libm's tanhf: both builds must use the same version.
    let root = workspace_root();
    let ws = locked_version(&root.join("Cargo.lock"), "libm");
    let fw = locked_version(&root.join("firmware/qemu-trace/Cargo.lock"), "libm");
    assert!(ws.is_some(), "no libm in the workspace Cargo.lock");
    assert_eq!(
        ws, fw,
        "libm versions differ between workspace and firmware"
    );
}
