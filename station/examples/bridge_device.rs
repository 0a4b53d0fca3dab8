//! A reference external device for the UDP bridge (docs/BRIDGE.md): it plays, over the
//! bridge, what a station would otherwise simulate inside itself, using the `teleop-sim`
//! models.
//!
//! - `--role master`: a palpating hand on a simulated Phantom Omni, at 1 kHz. Sends `Stylus`
//!   packets to a `master-station` started with `--device udp`, renders the `Force` packets it
//!   gets back (saturated at 3.3 N) and feels them. The hand starts once the station answers.
//! - `--role slave`: the robot axis, the tissue and the force sensor (10 kHz physics averaged
//!   to 200 Hz readings). Sends `RobotState` packets to a `slave-station` started with
//!   `--device udp` and follows the `Command` targets it gets back.
//!
//! Both follow the bridge's silence rule (`teleop_wire::bridge::silence`, docs/BRIDGE.md):
//! once the station has sent nothing valid for 50 ms the hand feels the force ramp to 0 and the
//! robot holds where it is, until the station is heard again.
//!
//! ```text
//! cargo run -p teleop-station --example bridge_device -- --role slave
//! cargo run -p teleop-station --example bridge_device -- --role master --duration-s 60
//! ```
//!
//! Flags: `--role master|slave`, `--bind ADDR` (this process; default 127.0.0.1:7091 for
//! master, 127.0.0.1:7093 for slave — the stations' default `peer`), `--station ADDR` (the
//! station's `bind`; default 127.0.0.1:7090 / 127.0.0.1:7092), `--env NAME` (slave: foam,
//! tissue, foam-to-tissue; default foam), `--duration-s T` (default: until killed). One line
//! on stdout per second with the state and the bridge counters.

use std::net::SocketAddr;
use std::time::{Duration, Instant};
use teleop_sim::device::{DeviceConfig, HapticDevice};
use teleop_sim::environment::Environment;
use teleop_sim::operator::{Operator, OperatorKind, OperatorParams, PalpationParams};
use teleop_sim::robot::{RobotConfig, SlaveRobot};
use teleop_sim::sensor::{ForceSensor, SensorConfig};
use teleop_station::bridge::endpoint::{Endpoint, EndpointConfig};
use teleop_wire::bridge::silence::{HapticOutput, RobotTarget, SILENCE_US};
use teleop_wire::bridge::{Kind, Limits, Payload, RobotState, Stylus};

/// The endpoint's own silence timeout, ms: the bridge's deadline (the rule itself is
/// [`HapticOutput`] and [`RobotTarget`]).
const STATION_TIMEOUT_MS: f64 = SILENCE_US as f64 / 1000.0;

#[derive(Debug)]
struct Args {
    role: String,
    bind: SocketAddr,
    station: SocketAddr,
    env: String,
    duration: Option<Duration>,
}

fn parse_args() -> Result<Args, String> {
    let mut role = None;
    let (mut bind, mut station, mut env, mut duration) = (None, None, "foam".to_owned(), None);
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag}: expected a value"));
        let addr = |v: String| {
            v.parse::<SocketAddr>()
                .map_err(|_| format!("{flag} {v}: expected ip:port"))
        };
        match flag.as_str() {
            "--role" => role = Some(value()?),
            "--bind" => bind = Some(addr(value()?)?),
            "--station" => station = Some(addr(value()?)?),
            "--env" => env = value()?,
            "--duration-s" => {
                let v = value()?;
                let s: f64 = v
                    .parse()
                    .ok()
                    .filter(|s: &f64| s.is_finite() && *s > 0.0)
                    .ok_or(format!("--duration-s {v}: expected seconds > 0"))?;
                duration = Some(Duration::from_secs_f64(s));
            }
            "-h" | "--help" => return Err(String::new()),
            other => return Err(format!("unknown flag {other}")),
        }
    }
    let role = role.ok_or("--role master|slave is required")?;
    let (b, s) = match role.as_str() {
        "master" => ("127.0.0.1:7091", "127.0.0.1:7090"),
        "slave" => ("127.0.0.1:7093", "127.0.0.1:7092"),
        other => return Err(format!("--role {other}: expected master or slave")),
    };
    Ok(Args {
        bind: bind.unwrap_or_else(|| b.parse().expect("a literal address")),
        station: station.unwrap_or_else(|| s.parse().expect("a literal address")),
        role,
        env,
        duration,
    })
}

fn main() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            if !e.is_empty() {
                eprintln!("bridge_device: {e}");
            }
            eprintln!(
                "usage: bridge_device --role master|slave [--bind ADDR] [--station ADDR] \
                 [--env foam|tissue|foam-to-tissue] [--duration-s T]"
            );
            std::process::exit(2);
        }
    };
    let result = match args.role.as_str() {
        "master" => run_master(&args),
        _ => run_slave(&args),
    };
    if let Err(e) = result {
        eprintln!("bridge_device: {e}");
        std::process::exit(1);
    }
}

fn endpoint(args: &Args, expect: Kind, now_us: u64) -> Result<Endpoint, String> {
    let cfg = EndpointConfig {
        bind: args.bind,
        peer: args.station,
        allow_remote: false,
        timeout_ms: STATION_TIMEOUT_MS,
    };
    cfg.validate().map_err(|e| e.to_string())?;
    Endpoint::open(&cfg, expect, Limits::WIRE, "station", now_us)
        .map_err(|e| format!("--bind {}: {e}", args.bind))
}

/// Absolute-deadline ticks at `period`, until `duration`.
struct Clock {
    start: Instant,
    next: Instant,
    period: Duration,
    end: Option<Instant>,
}

impl Clock {
    fn new(period: Duration, duration: Option<Duration>) -> Self {
        let start = Instant::now();
        Clock {
            start,
            next: start,
            period,
            end: duration.map(|d| start + d),
        }
    }

    /// Waits for the next tick; its time in µs since the start, or None when over.
    fn tick(&mut self) -> Option<u64> {
        self.next += self.period;
        if self.end.is_some_and(|e| self.next > e) {
            return None;
        }
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
        } else if now - self.next > 10 * self.period {
            self.next = now; // far behind (suspended?): skip ahead rather than burst
        }
        Some(self.next.duration_since(self.start).as_micros() as u64)
    }
}

/// The once-a-second stdout line's timing and its bridge counters.
struct StatusLine {
    /// The next line is due at this tick time, µs.
    next_us: u64,
}

impl StatusLine {
    /// The first line at 1 s.
    fn new() -> Self {
        StatusLine { next_us: 1_000_000 }
    }

    /// When a line is due at `now_us` (then the next is due a second later): the counters'
    /// part of it.
    fn due(&mut self, now_us: u64, ep: &Endpoint) -> Option<String> {
        if now_us < self.next_us {
            return None;
        }
        self.next_us += 1_000_000;
        let c = ep.counters();
        Some(format!(
            "sent={} valid={} invalid={}",
            c.sent, c.valid, c.invalid
        ))
    }
}

/// The hand on the Omni: 1 kHz, Stylus out, Force in.
fn run_master(args: &Args) -> Result<(), String> {
    let params = OperatorParams {
        palpation: PalpationParams {
            cycles: 1000,
            ..PalpationParams::default()
        },
        ..OperatorParams::default()
    };
    let mut operator =
        Operator::new(OperatorKind::Palpation, 1, params).map_err(|e| e.to_string())?;
    let mut device = HapticDevice::new(DeviceConfig::default()).map_err(|e| e.to_string())?;
    let mut clock = Clock::new(Duration::from_millis(1), args.duration);
    let mut ep = endpoint(args, Kind::Force, 0)?;
    println!(
        "bridge_device master: stylus to {} from {}",
        args.station, args.bind
    );
    let dt_s = 0.001;
    let (mut t_s, mut started) = (0.0, false);
    let mut output = HapticOutput::new();
    let mut status = StatusLine::new();
    while let Some(now_us) = clock.tick() {
        if let Some(p) = ep.poll(now_us) {
            if let Payload::Force(f) = p.payload {
                output.heard(now_us, f);
                started = true;
            }
        }
        // The station's force, or 0 N once it is silent, ramped; the motors saturate it.
        let felt_n = device.render_force(output.at(now_us));
        let hand = if started {
            t_s += dt_s;
            operator.step(t_s - dt_s, dt_s, felt_n)
        } else {
            operator.step(0.0, 0.0, 0.0)
        };
        let r = device.read(t_s, hand.x_mm, hand.xdot_mm_s);
        ep.send(
            now_us,
            Payload::Stylus(Stylus {
                x_mm: r.x_mm,
                v_mm_s: r.xdot_mm_s,
            }),
        );
        if let Some(counters) = status.due(now_us, &ep) {
            println!(
                "t={:.0}s phase={:?} x_mm={:.2} felt_n={:.3} {counters}",
                now_us as f64 * 1e-6,
                operator.phase(),
                r.x_mm,
                felt_n,
            );
        }
    }
    Ok(())
}

/// The robot, tissue and sensor: 200 Hz, RobotState out, Command in.
fn run_slave(args: &Args) -> Result<(), String> {
    let mut env = Environment::preset(&args.env).map_err(|e| format!("--env: {e}"))?;
    let robot_cfg = RobotConfig {
        x0_mm: -5.0,
        ..RobotConfig::default()
    };
    let mut robot = SlaveRobot::new(robot_cfg).map_err(|e| e.to_string())?;
    let sensor_cfg = SensorConfig::default();
    let mut sensor = ForceSensor::new(sensor_cfg, 1).map_err(|e| e.to_string())?;
    let period = Duration::from_secs_f64(sensor_cfg.output_period_s());
    let h_s = sensor_cfg.sample_period_s();
    let mut clock = Clock::new(period, args.duration);
    let mut ep = endpoint(args, Kind::Command, 0)?;
    println!(
        "bridge_device slave: robot state to {} from {}",
        args.station, args.bind
    );
    let (mut force_n, mut t_s) = (0.0, 0.0);
    let mut target = RobotTarget::new();
    let mut status = StatusLine::new();
    while let Some(now_us) = clock.tick() {
        if let Some(p) = ep.poll(now_us) {
            if let Payload::Command(c) = p.payload {
                target.heard(now_us, c);
            }
        }
        // The station's target, or where the tool is once the station is silent, held.
        let target_mm = target.at(now_us, robot.state().x_mm);
        // One reading's worth of physics under the newest target.
        for _ in 0..sensor_cfg.block {
            let st = robot.state();
            let f = env.force_n(t_s, st.x_mm, st.xdot_mm_s);
            if let Some(reading) = sensor.push(f) {
                force_n = reading;
            }
            robot.step(h_s, target_mm, f);
            t_s += h_s;
        }
        let st = robot.state();
        ep.send(
            now_us,
            Payload::RobotState(RobotState {
                x_mm: st.x_mm,
                v_mm_s: st.xdot_mm_s,
                f_n: force_n,
            }),
        );
        if let Some(counters) = status.due(now_us, &ep) {
            println!(
                "t={:.0}s x_mm={:.2} target_mm={:.2} force_n={:.3} depth_mm={:.2} {counters}",
                now_us as f64 * 1e-6,
                st.x_mm,
                target_mm,
                force_n,
                st.x_mm - env.surface_mm(t_s),
            );
        }
    }
    Ok(())
}
