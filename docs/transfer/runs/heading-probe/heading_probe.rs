// The heading probe of docs/experiments.md (2026-12-22): copy to sim-harness/examples/ and
//   cargo run --release -p sim-harness --example heading_probe -- GENOME SEED > probe.csv
// (env SETTLE=s and DURATION=s override the settle and the episode length).
// One row per net update of the steering test's episode (paper noise, 45° at 30 s): run
// time, the torso's true heading, the integral of its world z rate, the IMU's gyro sums
// and sample count since the previous row, the latest registers, the bias the rig
// measured, the controller's yaw, the torso quaternion and the IMU's true bias (LSB).
use sim_harness::episode::Episode;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let genome = controller::Genome::from_json(&std::fs::read_to_string(&args[1]).unwrap()).unwrap();
    let seed: u64 = args[2].parse().unwrap();
    let mut nominal = sim_harness::transfer::nominal_config(120.0);
    nominal.noise = sim_harness::NoiseLevel::Paper.config();
    let mut cfg = sim_harness::steer::steer_config(&nominal, &sim_harness::steer::SteerTest::default());
    if let Ok(v) = std::env::var("SETTLE") { cfg.settle_s = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("DURATION") { cfg.duration_s = v.parse().unwrap(); }
    let mut ep = Episode::new(&genome, &cfg, seed).unwrap();
    let torso = sim_harness::RobotModel::bioloid().root_link();
    let mut last_tick = 0;
    let mut last_count = ep.sensors().map_or(0, |r| r.imu().sample().count);
    let mut sums = [0i64; 3];
    let mut n = 0u16;
    let mut world = 0.0f64;
    let mut prev: Option<[f32; 4]> = None;
    println!("t,true,world,sx,sy,sz,n,gx,gy,gz,ax,ay,az,bx,by,bz,yaw,qx,qy,qz,qw,tbx,tby,tbz");
    while !ep.is_done() {
        ep.step();
        let (_, q) = ep.world().link_pose(torso);
        if let Some(b) = prev {
            let [ax, ay, az, aw] = q;
            let [bx, by, bz, bw] = [-b[0], -b[1], -b[2], b[3]];
            let mut d = [aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz];
            if d[3] < 0.0 { d = d.map(|x| -x); }
            if ep.controller().tick() > 0 { world += f64::from(2.0 * d[2]); }
        }
        prev = Some(q);
        let Some(rig) = ep.sensors() else { return };
        let s = rig.imu().sample();
        if s.count != last_count {
            let k = s.count.wrapping_sub(last_count);
            last_count = s.count;
            for a in 0..3 { sums[a] += i64::from(s.gyro_raw[a]) * i64::from(k); }
            n += k;
        }
        let c = ep.controller();
        if c.tick() != last_tick {
            last_tick = c.tick();
            let m = ep.metrics();
            let b = rig.gyro_bias_raw();
            let tb = rig.imu().gyro_bias_dps().map(|x| x * 131.0);
            println!("{:.3},{:.4},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.4},{},{},{},{},{},{},{}", m.survived_s, m.heading_rad, world, sums[0], sums[1], sums[2], n, s.gyro_raw[0], s.gyro_raw[1], s.gyro_raw[2], s.accel_raw[0], s.accel_raw[1], s.accel_raw[2], b[0], b[1], b[2], c.yaw_rad(), q[0], q[1], q[2], q[3], tb[0], tb[1], tb[2]);
            sums = [0; 3];
            n = 0;
        }
    }
}
