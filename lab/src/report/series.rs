//! The time series the plots take: plain vectors, handed over by whoever ran the trial.
//! Non-finite samples are allowed anywhere; plots leave a gap there.

use super::ReportError;

/// A force–indentation profile of one trial (thesis Fig. 5.2, 5.5, 5.8, 5.11): force against
/// penetration for the master (predicted or rendered feedback force against master
/// penetration) and the slave (measured force against slave penetration).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ForceIndentation {
    /// What the profile shows, e.g. the mode and delay: "hc, 150 ms".
    pub label: String,
    /// Master samples (x_mm, F_N): penetration from the surface in mm, force in N.
    pub master: Vec<(f64, f64)>,
    /// Slave samples (x_mm, F_N).
    pub slave: Vec<(f64, f64)>,
}

/// Forces over time (thesis Fig. 5.3, 5.9): the slave's measured force and the master's force.
/// The two stations sample at different rates, so each has its own time base.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ForceTime {
    /// Slave samples (t_s, F_N): measured environment force.
    pub slave: Vec<(f64, f64)>,
    /// Master samples (t_s, F_N): feedback force.
    pub master: Vec<(f64, f64)>,
}

impl ForceTime {
    /// Both forces on one time base. Fails if the three vectors differ in length.
    pub fn on_common_time(
        t_s: &[f64],
        slave_n: &[f64],
        master_n: &[f64],
    ) -> Result<ForceTime, ReportError> {
        same_len(
            "ForceTime",
            ("t_s", t_s.len()),
            &[("slave_n", slave_n.len())],
        )?;
        same_len(
            "ForceTime",
            ("t_s", t_s.len()),
            &[("master_n", master_n.len())],
        )?;
        Ok(ForceTime {
            slave: t_s.iter().copied().zip(slave_n.iter().copied()).collect(),
            master: t_s.iter().copied().zip(master_n.iter().copied()).collect(),
        })
    }
}

/// Estimated environment parameters and the forgetting factor over time (thesis Fig. 6.14,
/// 6.15). All vectors are parallel to `t_s`; use NaN where a value does not exist (e.g. `n`
/// under Kelvin-Voigt).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamsTrace {
    /// Time, s.
    pub t_s: Vec<f64>,
    /// Stiffness K: N/mm (Kelvin-Voigt) or N/mm^n (Hunt-Crossley).
    pub k: Vec<f64>,
    /// Damping B: N·s/mm (Kelvin-Voigt) or N·s/mm^(n+1) (Hunt-Crossley).
    pub b: Vec<f64>,
    /// Hunt-Crossley exponent n, dimensionless.
    pub n: Vec<f64>,
    /// Forgetting factor λ, dimensionless, in [λ_min, 1].
    pub lambda: Vec<f64>,
}

impl ParamsTrace {
    /// Checks that every vector is as long as `t_s`.
    pub fn check(&self) -> Result<(), ReportError> {
        same_len(
            "ParamsTrace",
            ("t_s", self.t_s.len()),
            &[
                ("k", self.k.len()),
                ("b", self.b.len()),
                ("n", self.n.len()),
                ("lambda", self.lambda.len()),
            ],
        )
    }
}

fn same_len(
    series: &'static str,
    (reference, expected): (&'static str, usize),
    fields: &[(&'static str, usize)],
) -> Result<(), ReportError> {
    for &(field, found) in fields {
        if found != expected {
            return Err(ReportError::SeriesLength {
                series,
                field,
                reference,
                found,
                expected,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn length_mismatches_are_errors_that_name_the_field() {
        let p = ParamsTrace {
            t_s: vec![0.0, 1.0],
            k: vec![1.0, 1.0],
            b: vec![0.1, 0.1],
            n: vec![2.0],
            lambda: vec![1.0, 1.0],
        };
        let e = p.check().unwrap_err();
        assert!(matches!(
            e,
            ReportError::SeriesLength {
                field: "n",
                found: 1,
                expected: 2,
                ..
            }
        ));
        assert!(
            e.to_string().contains("`n` has 1 samples, expected 2"),
            "{e}"
        );

        let e = ForceTime::on_common_time(&[0.0, 1.0], &[1.0, 2.0], &[1.0]).unwrap_err();
        assert!(e.to_string().contains("master_n"), "{e}");
        let ft = ForceTime::on_common_time(&[0.0, 1.0], &[1.0, 2.0], &[3.0, 4.0]).unwrap();
        assert_eq!(ft.slave, [(0.0, 1.0), (1.0, 2.0)]);
        assert_eq!(ft.master, [(0.0, 3.0), (1.0, 4.0)]);
    }
}
