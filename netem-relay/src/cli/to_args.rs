//! The impairment options written back as a command line: what another program (the lab's
//! `demo` and live `sweep`) passes to `netem` for an impairment it parsed or built, and how
//! a sweep records its per-direction options in `sweep.json`. Parsing the result gives the
//! same impairment back (tested below), so the relay validates exactly what the caller meant.

use clap::ValueEnum;
use teleop_netem::{LinkConfig, Loss, PathConfig};

use super::{
    Impairment, LinkArgs, Opt, Scope, CORRELATION, DELAY, DUPLICATE, GEMODEL, JITTER, JITTER_DIST,
    LOSS, QUEUE, RATE, REORDER,
};
use crate::impairment::JitterDist;

impl LinkArgs {
    /// The options of `link` that differ from the ideal link's ([`LinkConfig::default`]).
    pub fn differing_from_default(link: &LinkConfig) -> LinkArgs {
        let ideal = LinkConfig::default();
        fn differs<T: PartialEq + Clone>(value: &T, ideal: &T) -> Option<T> {
            (value != ideal).then(|| value.clone())
        }
        LinkArgs {
            delay_ms: differs(&link.delay_ms, &ideal.delay_ms),
            jitter_ms: differs(&link.jitter_ms, &ideal.jitter_ms),
            jitter_dist: differs(&link.jitter_distribution, &ideal.jitter_distribution),
            correlation: differs(&link.jitter_correlation, &ideal.jitter_correlation),
            loss: differs(&link.loss, &ideal.loss),
            reorder: differs(&link.reorder_probability, &ideal.reorder_probability),
            duplicate: differs(&link.duplicate_probability, &ideal.duplicate_probability),
            rate_kbit: link.rate_kbit,
            queue_limit: differs(&link.queue_limit_packets, &ideal.queue_limit_packets),
        }
    }

    /// Whether no option is given.
    pub fn is_empty(&self) -> bool {
        *self == LinkArgs::default()
    }

    /// The given options of `scope`, as `--name value` pairs, in the help's order.
    fn push_args(&self, scope: Scope, out: &mut Vec<String>) {
        let mut push = |opt: Opt, value: String| {
            out.push(format!("--{}", opt.name(scope)));
            out.push(value);
        };
        // `f64`'s Display is the shortest text that parses back to the same value.
        let num = |v: f64| v.to_string();
        if let Some(v) = self.delay_ms {
            push(DELAY, num(v));
        }
        if let Some(v) = self.jitter_ms {
            push(JITTER, num(v));
        }
        if let Some(d) = self.jitter_dist {
            let name = JitterDist::from(d)
                .to_possible_value()
                .map(|v| v.get_name().to_owned())
                .unwrap_or_default();
            push(JITTER_DIST, name);
        }
        if let Some(v) = self.correlation {
            push(CORRELATION, num(v));
        }
        match self.loss {
            None => {}
            Some(Loss::None) => push(LOSS, "0".to_owned()),
            Some(Loss::Random { probability }) => push(LOSS, num(probability)),
            Some(Loss::GilbertElliott(ge)) => push(
                GEMODEL,
                [ge.p, ge.r, ge.loss_bad, ge.loss_good].map(num).join(","),
            ),
        }
        if let Some(v) = self.reorder {
            push(REORDER, num(v));
        }
        if let Some(v) = self.duplicate {
            push(DUPLICATE, num(v));
        }
        if let Some(v) = self.rate_kbit {
            push(RATE, num(v));
        }
        if let Some(n) = self.queue_limit {
            push(QUEUE, n.to_string());
        }
    }
}

impl Impairment {
    /// The options given, as the command line that gives them: the general ones, then the
    /// `--down-*`, then the `--up-*` ones.
    pub fn to_args(&self) -> Vec<String> {
        let mut out = Vec::new();
        self.both.push_args(Scope::Both, &mut out);
        self.down.push_args(Scope::Down, &mut out);
        self.up.push_args(Scope::Up, &mut out);
        out
    }

    /// Whether no option is given.
    pub fn is_empty(&self) -> bool {
        self.both.is_empty() && self.down.is_empty() && self.up.is_empty()
    }
}

/// The `--down-*` and `--up-*` options that make `netem` impair each direction as `path`
/// does (nothing for what the ideal link already is). `netem` checks them as it checks any
/// option, so a bad value is refused there with the option's name.
pub fn path_config_args(path: &PathConfig) -> Vec<String> {
    Impairment {
        both: LinkArgs::default(),
        down: LinkArgs::differing_from_default(&path.down),
        up: LinkArgs::differing_from_default(&path.up),
    }
    .to_args()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::Cli;
    use clap::Parser;
    use teleop_netem::{GilbertElliott, JitterDistribution};

    fn parse(args: &[String]) -> Cli {
        let mut argv: Vec<String> = [
            "netem",
            "--listen",
            "127.0.0.1:0",
            "--forward",
            "127.0.0.1:9",
        ]
        .map(String::from)
        .to_vec();
        argv.extend_from_slice(args);
        Cli::try_parse_from(argv).unwrap()
    }

    #[test]
    fn a_path_written_as_options_parses_back_to_itself() {
        let path = PathConfig {
            down: LinkConfig {
                delay_ms: 12.5,
                jitter_ms: 0.1 + 0.2,
                jitter_distribution: JitterDistribution::ParetoNormal,
                jitter_correlation: 0.25,
                loss: Loss::GilbertElliott(GilbertElliott {
                    p: 0.01,
                    r: 0.25,
                    loss_bad: 0.9,
                    loss_good: 0.001,
                }),
                reorder_probability: 0.05,
                duplicate_probability: 0.01,
                rate_kbit: Some(2000.0),
                queue_limit_packets: 50,
            },
            up: LinkConfig {
                delay_ms: 80.0,
                loss: Loss::random(1.0 / 3.0),
                ..LinkConfig::default()
            },
        };
        let args = path_config_args(&path);
        assert!(args.contains(&"--down-gemodel".to_owned()), "{args:?}");
        assert!(args.contains(&"--up-delay-ms".to_owned()), "{args:?}");
        assert!(
            !args.contains(&"--up-jitter-ms".to_owned()),
            "defaults are left out"
        );
        assert_eq!(parse(&args).relay_config().unwrap().path, path);
        assert!(path_config_args(&PathConfig::default()).is_empty());
    }

    #[test]
    fn options_written_back_are_the_options_given() {
        let given: Vec<String> = [
            "--jitter-ms",
            "2",
            "--loss",
            "1%",
            "--down-delay-ms",
            "5",
            "--up-rate-kbit",
            "300",
            "--up-jitter-dist",
            "uniform",
            "--queue-limit",
            "7",
        ]
        .map(String::from)
        .to_vec();
        let cli = parse(&given);
        let again = parse(&cli.impairment.to_args());
        assert_eq!(again.impairment, cli.impairment);
        assert_eq!(cli.impairment.both.loss, Some(Loss::random(0.01)));
        assert!(!cli.impairment.is_empty() && Impairment::default().is_empty());
    }
}
