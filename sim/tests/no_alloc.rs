//! The simulated worlds allocate nothing per tick: a counting global allocator over a minute of
//! virtual time of each (issue 13: a trial's physics is 600 000 sub-steps a minute, and none
//! of them may touch the heap).
//!
//! The counter is per thread, so no other test's (or the harness's) allocations are counted.

#[path = "../../tools/bench/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;
use teleop_sim::{
    DeviceConfig, Environment, ForceSensor, HapticDevice, MasterWorld, Operator, OperatorKind,
    OperatorParams, RobotConfig, SensorConfig, SlaveRobot, SlaveWorld,
};

#[test]
fn a_minute_of_either_world_allocates_nothing_after_its_first_tick() {
    // The counter counts: a Vec does show up.
    let a0 = allocations();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations() > a0 && v.len() == 16);

    // The slave's world: 12 000 ticks of 5 ms, 600 000 sub-steps of robot, material and
    // sensor, in and out of contact, on every preset (the switch included).
    for preset in ["foam", "tissue", "foam-to-tissue"] {
        let robot = SlaveRobot::new(RobotConfig::default()).unwrap();
        let sensor = ForceSensor::new(SensorConfig::default(), 3).unwrap();
        let mut w = SlaveWorld::new(Environment::preset(preset).unwrap(), robot, sensor, 0);
        w.actuate(2.0, 0.0);
        w.sample(5_000);
        let a0 = allocations();
        let mut felt = 0.0f64;
        for k in 2..=12_000u64 {
            let t_s = k as f64 * 5e-3;
            // In to 6 mm, ±4 mm strokes at 0.5 Hz: out of contact at the top of each.
            w.actuate(
                (t_s * 1.5).min(6.0) + 4.0 * (std::f64::consts::PI * t_s).sin(),
                0.0,
            );
            felt = felt.max(w.sample(k * 5_000).force_n);
        }
        assert_eq!(allocations() - a0, 0, "{preset}: the slave world allocated");
        assert!(felt > 1.0, "{preset}: the tool pressed in ({felt} N)");
    }

    // The master's world: 60 000 ticks of 1 ms, operator and device under a rendered force.
    let op = Operator::new(OperatorKind::Palpation, 3, OperatorParams::default()).unwrap();
    let mut w = MasterWorld::new(op, HapticDevice::new(DeviceConfig::default()).unwrap());
    w.rest();
    // The device's velocity window fills in its first readings.
    for k in 1..=20u64 {
        w.step(k as f64 * 1e-3, 1e-3);
    }
    let a0 = allocations();
    for k in 21..=60_000u64 {
        let tick = w.step(k as f64 * 1e-3, 1e-3);
        w.render(if tick.hand.x_mm > 0.0 {
            0.3 * tick.hand.x_mm
        } else {
            0.0
        });
    }
    assert_eq!(allocations() - a0, 0, "the master world allocated");
}
