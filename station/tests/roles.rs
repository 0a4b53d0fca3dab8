//! Both roles through the shared pieces: the command line, the file's defaults and the
//! `[devices.udp]` section, each checked once for the master and once for the slave.

use teleop_station::bridge::section::{ForceMax, UdpDefaults, UdpDeviceSection};
use teleop_station::cli::Cli;
use teleop_station::config_file::StationFile;
use teleop_station::role::{FileOf, FlagsOf};
use teleop_station::{Master, Role, Slave};
use teleop_wire::bridge::DeviceKind;
use teleop_wire::validate::{Bounds, FORCE_N};

fn the_documented_default_parses_back_to_the_defaults_and_lists_every_key<R: Role>() {
    let parsed = <FileOf<R>>::parse(
        <FileOf<R> as teleop_station::config_file::RoleSections>::DEFAULT_TOML,
        "default.toml",
    )
    .unwrap();
    assert_eq!(parsed, <FileOf<R>>::default());
    // Every key the defaults serialise to is written out in the template (absent
    // optional keys such as filter_x_hz are commented there).
    let written: toml::Value =
        toml::from_str(<FileOf<R> as teleop_station::config_file::RoleSections>::DEFAULT_TOML)
            .unwrap();
    let defaults = toml::Value::try_from(<FileOf<R>>::default()).unwrap();
    assert_eq!(written, defaults);
    parsed.validate().unwrap();
}

#[test]
fn the_masters_documented_default_is_its_defaults() {
    the_documented_default_parses_back_to_the_defaults_and_lists_every_key::<Master>();
}

#[test]
fn the_slaves_documented_default_is_its_defaults() {
    the_documented_default_parses_back_to_the_defaults_and_lists_every_key::<Slave>();
}

fn the_device_flag_and_the_file_choose_the_bridge<R: Role>() {
    let cli =
        Cli::<FlagsOf<R>>::try_parse_from_for::<R, _, _>([R::SPEC.program(), "--device", "udp"])
            .unwrap();
    assert_eq!(
        *cli.settings().unwrap().shared_keys().device,
        DeviceKind::Udp
    );
    let cli = Cli::<FlagsOf<R>>::try_parse_from_for::<R, _, _>([R::SPEC.program()]).unwrap();
    assert_eq!(
        *cli.settings().unwrap().shared_keys().device,
        DeviceKind::Sim
    );
    assert!(Cli::<FlagsOf<R>>::try_parse_from_for::<R, _, _>([
        R::SPEC.program(),
        "--device",
        "usb"
    ])
    .is_err());
    let text = "[devices]\nkind = \"udp\"\n[devices.udp]\nbind = \"10.1.2.3:7000\"\n";
    let mut file = <FileOf<R>>::parse(text, "x.toml").unwrap();
    assert_eq!(*file.shared_keys().device, DeviceKind::Udp);
    let e = file.validate().unwrap_err().to_string();
    assert!(e.contains("[devices.udp] bind = 10.1.2.3:7000"), "{e}");
    let typo = "[devices.udp]\ntimeout = 5.0\n";
    let e = <FileOf<R>>::parse(typo, "x.toml").unwrap_err();
    assert!(format!("{e:#}").contains("timeout"), "{e:#}");
}

#[test]
fn the_device_flag_and_the_file_choose_the_master_bridge() {
    the_device_flag_and_the_file_choose_the_bridge::<Master>();
}

#[test]
fn the_device_flag_and_the_file_choose_the_slave_bridge() {
    the_device_flag_and_the_file_choose_the_bridge::<Slave>();
}

fn help_of<R: Role>() -> String {
    Cli::<FlagsOf<R>>::command_for::<R>()
        .render_long_help()
        .to_string()
}

#[test]
fn each_role_has_its_name_flags_and_defaults_in_the_help() {
    let master = help_of::<Master>();
    for want in [
        "master-station: the surgeon's side",
        "--connect <ADDR>",
        "--operator <KIND>",
        "master.pem",
        "127.0.0.1:7080",
        "--print-default-config",
        "--duration-s",
        "Examples:",
    ] {
        assert!(master.contains(want), "{want:?} not in:\n{master}");
    }
    let slave = help_of::<Slave>();
    for want in [
        "slave-station: the robot's side",
        "--listen <ADDR>",
        "--env <NAME>",
        "slave.pem",
        "127.0.0.1:7081",
        "Seed of the simulated force sensor's noise",
    ] {
        assert!(slave.contains(want), "{want:?} not in:\n{slave}");
    }
    assert!(!slave.contains("--connect") && !master.contains("--listen"));
}

fn bad_sections_are_refused_by_key<D: UdpDefaults + Clone>() {
    UdpDeviceSection::<D>::default().validate().unwrap();
    let e = |s: UdpDeviceSection<D>| s.validate().unwrap_err().to_string();
    let remote = UdpDeviceSection::<D> {
        peer: "192.168.1.5:7091".parse().unwrap(),
        ..Default::default()
    };
    assert!(
        e(remote.clone()).starts_with("[devices.udp] peer = 192.168.1.5:7091: expected a loopback")
    );
    UdpDeviceSection {
        allow_remote: true,
        ..remote
    }
    .validate()
    .unwrap();
    let s = e(UdpDeviceSection {
        bind: "0.0.0.0:7092".parse().unwrap(),
        ..Default::default()
    });
    assert!(
        s.starts_with("[devices.udp] bind = 0.0.0.0:7092: expected a loopback"),
        "{s}"
    );
    for x_range_mm in [[5.0, -5.0], [f64::NAN, 1.0]] {
        let e2 = e(UdpDeviceSection {
            x_range_mm,
            ..Default::default()
        });
        assert!(e2.contains("x_range_mm"), "{e2}");
    }
    let e3 = e(UdpDeviceSection {
        v_max_mm_s: f64::INFINITY,
        ..Default::default()
    });
    assert!(e3.contains("v_max_mm_s"), "{e3}");
    assert!(e(UdpDeviceSection {
        timeout_ms: 0.0,
        ..Default::default()
    })
    .contains("timeout_ms"));
}

#[test]
fn bad_master_sections_are_refused_by_key() {
    bad_sections_are_refused_by_key::<Master>();
}

#[test]
fn bad_slave_sections_are_refused_by_key() {
    bad_sections_are_refused_by_key::<Slave>();
    let e = UdpDeviceSection::<Slave> {
        f_max_n: ForceMax(-1.0),
        ..Default::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("f_max_n = -1"), "{e}");
}

#[test]
fn only_the_slaves_section_has_f_max_n() {
    let text = "bind = \"127.0.0.1:1\"\nf_max_n = 5.0\n";
    let e = toml::from_str::<UdpDeviceSection<Master>>(text).unwrap_err();
    assert!(
        e.to_string()
            .contains("unknown field `f_max_n`, expected one of `bind`"),
        "{e}"
    );
    let s: UdpDeviceSection<Slave> = toml::from_str(text).unwrap();
    assert_eq!(s.f_max_n, ForceMax(5.0));
    assert_eq!(s.limits().f_n, Bounds::symmetric(5.0, "N"));
    let m = toml::to_string(&UdpDeviceSection::<Master>::default()).unwrap();
    assert!(!m.contains("f_max_n"), "{m}");
    assert_eq!(UdpDeviceSection::<Master>::default().limits().f_n, FORCE_N);
}
