//! The models wired together the way a station pair uses them: operator → device → slave robot
//! → foam → force sensor → (direct force feedback, no network delay) → device → operator.
//! Master at 1 kHz, slave at 200 Hz with the sensor sampled at 10 kHz.

use teleop_sim::{
    DeviceConfig, Environment, ForceSensor, HapticDevice, Operator, OperatorKind, OperatorParams,
    Phase, RobotConfig, SensorConfig, SlaveRobot,
};

#[test]
fn direct_force_feedback_palpation_of_foam_without_delay() {
    let mut params = OperatorParams::default();
    params.palpation.palpation_s = 10.0;
    let mut op = Operator::new(OperatorKind::Palpation, 42, params).unwrap();
    let mut device = HapticDevice::new(DeviceConfig::default()).unwrap();
    let mut robot = SlaveRobot::new(RobotConfig {
        x0_mm: -5.0,
        ..Default::default()
    })
    .unwrap();
    let mut env = Environment::preset("foam").unwrap();
    let mut sensor = ForceSensor::new(SensorConfig::default(), 42).unwrap();

    let dt_m = 1e-3;
    let (mut f_felt, mut f_s) = (0.0, 0.0);
    let mut f_env = 0.0;
    let (mut peak_palp, mut min_palp) = (0.0f64, f64::MAX);
    let mut phases = vec![op.phase()];
    for k in 1..=60_000 {
        let t = k as f64 * dt_m;
        let hand = op.step(t, dt_m, f_felt);
        let reading = device.read(t, hand.x_mm, hand.xdot_mm_s);
        if k % 5 == 0 {
            // Slave tick (200 Hz): 50 sensor samples at 10 kHz while the robot moves.
            let x_cmd = reading.x_mm;
            for _ in 0..50 {
                let s = robot.step(1e-4, x_cmd, f_env);
                f_env = env.force_n(t, s.x_mm, s.xdot_mm_s);
                if let Some(f) = sensor.push(f_env) {
                    f_s = f;
                }
            }
            if op.phase() == Phase::Palpation {
                peak_palp = peak_palp.max(f_env);
                min_palp = min_palp.min(f_env);
            }
        }
        f_felt = device.render_force(f_s);
        if *phases.last().unwrap() != op.phase() {
            phases.push(op.phase());
        }
        if op.phase() == Phase::Done {
            break;
        }
    }
    assert_eq!(
        phases,
        vec![
            Phase::Approach,
            Phase::Insertion,
            Phase::Palpation,
            Phase::Retraction,
            Phase::Done
        ]
    );
    // The thesis's direct-feedback trials peaked at 2.58–3.12 N (Table 5.2); here ≈ 2.9 N.
    assert!((2.3..=3.6).contains(&peak_palp), "peak {peak_palp}");
    assert!(min_palp > 0.2, "stayed in contact: {min_palp}");
    assert!(robot.state().x_mm < 0.0 && f_env == 0.0);
}
