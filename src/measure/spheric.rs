//! Consumes a run of the SPHERIC Test 2 scene (`scenes/spheric_test2.toml`,
//! whose `[[probe]]` P1-P8 and `[[gauge]]` H1-H4 stand where the MARIN
//! experiment's sensors did) read back from its `NAME_probes.csv`, and the
//! experiment's traces (`tests/data/spheric_test2.csv`), and produces the
//! probes as the comparison needs them and their errors against the
//! traces: the water heights' mean errors and P1's first peak.

use crate::probes::ProbeTable;

/// The scene's pressure probes: P1-P4 on the box face towards the water,
/// P5-P8 on its top (`scenes/spheric_test2.toml`).
pub const PRESSURE_COLUMNS: [&str; 8] = ["P1", "P2", "P3", "P4", "P5", "P6", "P7", "P8"];

/// The scene's height gauges.
pub const HEIGHT_COLUMNS: [&str; 4] = ["H1", "H2", "H3", "H4"];

/// One row of a run's probes: `pressure[k]` is sensor P(k+1) (Pa),
/// `height[k]` gauge H(k+1) (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time (s).
    pub time: f64,
    /// P1-P8 (Pa) as the run read them (`crate::probes::pressure`).
    pub pressure: [f64; 8],
    /// P1-P8 (Pa) after the scene's trailing moving average (`filter`).
    pub filtered: [f64; 8],
    /// H1-H4 (m).
    pub height: [f64; 4],
}

/// The samples of a run's probes file: the columns P1-P8, their
/// `_filtered` columns and H1-H4, by name.
pub fn samples(table: &ProbeTable) -> Result<Vec<Sample>, String> {
    let index = |name: String| {
        table
            .columns
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("the probes file has no column `{name}`"))
    };
    let pressure: Vec<usize> = PRESSURE_COLUMNS
        .iter()
        .map(|p| index(p.to_string()))
        .collect::<Result<_, _>>()?;
    let filtered: Vec<usize> = PRESSURE_COLUMNS
        .iter()
        .map(|p| index(format!("{p}{}", crate::probes::csv::FILTERED_SUFFIX)))
        .collect::<Result<_, _>>()?;
    let height: Vec<usize> = HEIGHT_COLUMNS
        .iter()
        .map(|h| index(h.to_string()))
        .collect::<Result<_, _>>()?;
    Ok(table
        .rows
        .iter()
        .map(|r| Sample {
            time: r[0],
            pressure: std::array::from_fn(|k| r[pressure[k]]),
            filtered: std::array::from_fn(|k| r[filtered[k]]),
            height: std::array::from_fn(|k| r[height[k]]),
        })
        .collect())
}

/// One line of the experiment's traces: `(t, [P1..P8], [H1..H4])`.
pub type Row = (f64, [f64; 8], [f64; 4]);

/// The experiment's traces, one [`Row`] per line.
pub fn parse_experiment(text: &str) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    let lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1);
    for (n, line) in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|f| f.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("line {}: {e}", n + 1))?;
        if v.len() != 13 {
            return Err(format!(
                "line {}: expected 13 columns, got {}",
                n + 1,
                v.len()
            ));
        }
        rows.push((
            v[0],
            std::array::from_fn(|k| v[1 + k]),
            std::array::from_fn(|k| v[9 + k]),
        ));
    }
    Ok(rows)
}

/// `values` (pairs `(t, y)` in time order) averaged over a centred window
/// of `width` seconds: the filter the comparison applies to both traces.
pub fn smoothed(values: &[(f64, f64)], width: f64) -> Vec<(f64, f64)> {
    values
        .iter()
        .map(|&(t, _)| {
            let window: Vec<f64> = values
                .iter()
                .filter(|(s, _)| (s - t).abs() <= 0.5 * width)
                .map(|p| p.1)
                .collect();
            (t, window.iter().sum::<f64>() / window.len() as f64)
        })
        .collect()
}

/// The figures the issue judges a run by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figures {
    /// Mean absolute error of H2 and H4 (m) over the compared times.
    pub height_mae: [f64; 2],
    /// Time (s) and value (Pa) of P1's first peak in the simulation, after
    /// the comparison's centred 5 ms window ([`Sample::pressure`]).
    pub p1_peak: (f64, f64),
    /// The same in the run's own trailing moving average
    /// ([`Sample::filtered`]), which lags the centred window by half of it.
    pub p1_filtered_peak: (f64, f64),
    /// The same in the experiment.
    pub p1_peak_experiment: (f64, f64),
}

/// The first peak of `trace` (after smoothing): its largest value in
/// `[0, 0.8]` s, where the first impact on the box lies.
fn first_peak(trace: &[(f64, f64)]) -> (f64, f64) {
    trace
        .iter()
        .filter(|(t, _)| *t <= 0.8)
        .copied()
        .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a })
}

/// Compares the run with the experiment: height errors at the simulated
/// times (against the experiment's next sample, 1 kHz), P1's first peak after a 5 ms
/// window on both.
pub fn compare(samples: &[Sample], experiment: &[Row]) -> Figures {
    let at = |t: f64, probe: usize| {
        let k = experiment
            .partition_point(|r| r.0 < t)
            .min(experiment.len() - 1);
        experiment[k].2[probe]
    };
    let mae = |probe: usize| {
        let errors: Vec<f64> = samples
            .iter()
            .filter(|s| s.time <= experiment.last().map_or(0.0, |r| r.0))
            .map(|s| (s.height[probe] - at(s.time, probe)).abs())
            .collect();
        errors.iter().sum::<f64>() / errors.len().max(1) as f64
    };
    let simulated: Vec<(f64, f64)> = samples.iter().map(|s| (s.time, s.pressure[0])).collect();
    let filtered: Vec<(f64, f64)> = samples.iter().map(|s| (s.time, s.filtered[0])).collect();
    let measured: Vec<(f64, f64)> = experiment
        .iter()
        .filter(|r| r.0 <= 1.0)
        .map(|r| (r.0, r.1[0]))
        .collect();
    Figures {
        height_mae: [mae(1), mae(3)],
        p1_peak: first_peak(&smoothed(&simulated, 0.005)),
        p1_filtered_peak: first_peak(&filtered),
        p1_peak_experiment: first_peak(&smoothed(&measured, 0.005)),
    }
}
