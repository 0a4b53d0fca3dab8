//! A link cut, live (issue 6, point 1): slave-station, the netem relay and master-station on
//! 127.0.0.1, the relay's impairment switched to 100 % loss both ways for 2 s mid-session
//! with `PUT /api/netem`, then back. From the stations' logs and the slave's recording:
//!
//! - the slave's watchdog holds, within 100 ms of the cut (+ the relay's delay and a margin
//!   for a loaded machine: the last command's arrival is not logged, the cut is the bound);
//! - the master notices the silence and its force is 0 within 50 ms of noticing (its status
//!   lines every 10 ms, + one line and a margin);
//! - after the cut the same session carries on (no reconnection), the master hears the
//!   slave again, the slave tracks again, and the recorded target never jumps: every
//!   200 Hz step within the slave's speed limit (92 mm/s: 0.46 mm).
//!
//! The timing figures are printed for docs/RELIABILITY.md; the asserted bounds are the
//! issue's plus margins (no tighter wall-clock judgement).

use std::io::{BufReader, Read};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use teleop_link::keygen;
use teleop_tests::{
    http_addr, interrupt, log_field, log_time_s, master_exe, start_master, start_netem, start_slave,
};

const WAIT: Duration = Duration::from_secs(40);
/// The relay's API token (128 bits, as the relay requires).
const TOKEN: &str = "link-cut-test-token-0123456789";
/// The relay's one-way delay, ms.
const DELAY_MS: f64 = 20.0;
/// What a loaded two-core machine may add to a wall-clock figure, ms.
const MARGIN_MS: f64 = 150.0;

/// Now, on the same scale as [`log_time_s`] (UTC).
fn now_s() -> f64 {
    let d = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    let secs = d.as_secs();
    // Day of the month from days since the epoch (civil-from-days, H. Hinnant).
    let z = (secs / 86_400) as i64 + 719_468;
    let doe = z - z.div_euclid(146_097) * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    day as f64 * 86_400.0 + (secs % 86_400) as f64 + f64::from(d.subsec_micros()) * 1e-6
}

/// `PUT /api/netem` with `body`; panics unless 200.
fn put_netem(http: SocketAddr, token: &str, body: &str) {
    let resp = ureq::put(&format!("http://{http}/api/netem"))
        .set("Authorization", &format!("Bearer {token}"))
        .set("Content-Type", "application/json")
        .send_string(body);
    match resp {
        Ok(r) => assert_eq!(r.status(), 200),
        Err(e) => panic!("PUT /api/netem {body}: {e}"),
    }
}

#[test]
fn a_two_second_cut_at_the_relay_holds_fades_and_recovers_the_same_session_without_a_jump() {
    let dir = tempfile::tempdir().unwrap();
    keygen(&dir.path().join("certs")).unwrap();
    let d = dir.path();
    std::fs::write(d.join("token"), format!("{TOKEN}\n")).unwrap();
    // The master's status every 10 ms, to time the fade.
    let out = std::process::Command::new(master_exe())
        .arg("--print-default-config")
        .output()
        .unwrap();
    let config = String::from_utf8(out.stdout).unwrap().replacen(
        "status_every_s = 1.0",
        "status_every_s = 0.01",
        1,
    );
    assert!(config.contains("status_every_s = 0.01"));
    std::fs::write(d.join("master.toml"), config).unwrap();

    let (slave, slave_addr) = start_slave(
        d,
        "127.0.0.1:0",
        &["--mode", "auto", "--record", "slave.mcap"],
        WAIT,
    );
    let delay = DELAY_MS.to_string();
    let (netem, relay) = start_netem(
        d,
        slave_addr,
        &[
            "--delay-ms",
            &delay,
            "--http",
            "127.0.0.1:0",
            "--api-token-file",
            "token",
        ],
        WAIT,
    );
    let relay = relay.to_string();
    let http = http_addr(&netem, WAIT);
    let mut master = start_master(
        d,
        &relay,
        &[
            "--config",
            "master.toml",
            "--mode",
            "auto",
            "--duration-s",
            "30",
        ],
    );
    let hello = master.stderr_line(WAIT, |l| l.contains("the slave said hello"));
    assert!(hello.is_some(), "{}", master.stderr().join("\n"));
    // Mid-session: let the operator reach the tissue (contact) first.
    let contact = slave.stderr_line(WAIT, |l| l.contains("contact: estimating"));
    assert!(contact.is_some(), "{}", slave.stderr().join("\n"));
    std::thread::sleep(Duration::from_secs(2));

    let cut = "{\"down\": {\"loss\": 1.0}, \"up\": {\"loss\": 1.0}}";
    let restore = "{\"down\": {\"loss\": 0.0}, \"up\": {\"loss\": 0.0}}";
    let before = Instant::now();
    put_netem(http, TOKEN, cut);
    let cut_s = now_s() - before.elapsed().as_secs_f64() / 2.0;
    std::thread::sleep(Duration::from_secs(2));
    put_netem(http, TOKEN, restore);
    let restored_s = now_s();
    let heard = master.stderr_line(WAIT, |l| l.contains("the slave is heard again"));
    assert!(heard.is_some(), "{}", master.stderr().join("\n"));
    let tracking = slave.stderr_line(WAIT, |l| {
        l.contains("commands arriving, tracking") && log_time_s(l) > restored_s
    });
    assert!(tracking.is_some(), "{}", slave.stderr().join("\n"));
    std::thread::sleep(Duration::from_secs(2));
    interrupt(&master);
    let status = master.wait(WAIT);
    let mlog = master.stderr();
    assert!(status.success(), "{}", mlog.join("\n"));
    drop(netem);
    let slog = slave.stderr();

    // The slave held.
    let hold = slog
        .iter()
        .find(|l| l.contains("watchdog: no valid command, holding") && log_time_s(l) > cut_s)
        .unwrap_or_else(|| panic!("the slave never held:\n{}", slog.join("\n")));
    let hold_ms = (log_time_s(hold) - cut_s) * 1000.0;
    // The master noticed, and its force was 0 soon after.
    let stale = mlog
        .iter()
        .find(|l| l.contains("no word from the slave: fading") && log_time_s(l) > cut_s)
        .unwrap_or_else(|| panic!("the master never noticed:\n{}", mlog.join("\n")));
    let stale_s = log_time_s(stale);
    let zero = mlog
        .iter()
        .filter(|l| l.contains(" status ") && log_time_s(l) >= stale_s)
        .find(|l| log_field(l, "fade") == Some("0.00") && log_field(l, "force_n") == Some("0.000"))
        .unwrap_or_else(|| panic!("the force never reached 0:\n{}", mlog.join("\n")));
    let fade_ms = (log_time_s(zero) - stale_s) * 1000.0;
    let noticed_ms = (stale_s - cut_s) * 1000.0;
    eprintln!(
        "live cut (relay {DELAY_MS} ms): slave held {hold_ms:.0} ms after the cut, master \
         noticed after {noticed_ms:.0} ms, force 0 {fade_ms:.0} ms after noticing"
    );
    assert!(
        hold_ms <= 100.0 + DELAY_MS + MARGIN_MS,
        "the slave held {hold_ms:.0} ms after the cut"
    );
    assert!(
        fade_ms <= 50.0 + 10.0 + MARGIN_MS,
        "the force reached 0 {fade_ms:.0} ms after the master noticed"
    );
    // The same session throughout: no reconnection.
    assert!(
        !mlog.iter().any(|l| l.contains("session ended")),
        "{}",
        mlog.join("\n")
    );
    assert!(!mlog.iter().any(|l| l.contains("panicked")));
    assert!(mlog
        .iter()
        .filter(|l| l.contains(" status "))
        .all(|l| log_field(l, "session").is_none_or(|s| s == "0" || s == "1")));

    // No jump in the slave's target, in the whole recording.
    interrupt(&slave);
    let mut slave = slave;
    assert!(slave.wait(WAIT).success(), "{}", slave.stderr().join("\n"));
    let mut bytes = Vec::new();
    std::fs::File::open(d.join("slave.mcap"))
        .unwrap()
        .read_to_end(&mut bytes)
        .unwrap();
    let options = mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true);
    let mut prev: Option<f64> = None;
    let (mut steps_n, mut max_step) = (0u64, 0.0f64);
    for m in mcap::io::MessageReader::new_with_options(BufReader::new(&bytes[..]), options) {
        let Ok(m) = m else { break };
        if m.channel.topic != "/slave/sample" {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let target = v["target_mm"].as_f64().unwrap() + v["surface_mm"].as_f64().unwrap();
        if let Some(p) = prev {
            max_step = max_step.max((target - p).abs());
            steps_n += 1;
        }
        prev = Some(target);
    }
    eprintln!("recording: {steps_n} steps, largest {max_step:.3} mm");
    assert!(steps_n > 1_000, "{steps_n} steps");
    assert!(
        max_step <= 92.0 / 200.0 + 1e-9,
        "the target jumped {max_step} mm"
    );
}
