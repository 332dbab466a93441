//! What a sweep varies: grids, lists and Latin-hypercube ranges over any scenario key (the
//! `--set` names), parsed from the command line's words or a study's TOML, and expanded into
//! points in a fixed order.

use nanotele_core::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Errors in a sweep's specification: one line naming the problem and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpecError {
    /// A `--grid`, `--range`, `--list` or `--log` argument that does not parse.
    #[error("{flag} {arg:?}: {detail}")]
    Syntax {
        /// The flag.
        flag: &'static str,
        /// The argument as written.
        arg: String,
        /// What is wrong and what is allowed.
        detail: String,
    },
    /// A key that names no scenario parameter, or a value it refuses.
    #[error("{0}")]
    Scenario(String),
    /// Nothing to sweep, or a key given twice.
    #[error("{0}")]
    Shape(String),
}

/// A grid axis: COUNT values from START to STOP, evenly spaced (in log space with `log`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Scenario key.
    pub key: String,
    /// First value.
    pub start: f64,
    /// Last value.
    pub stop: f64,
    /// Number of values (>= 1).
    pub count: u32,
    /// Spaced evenly in log10.
    pub log: bool,
}

/// A list axis: the values as written (numbers or words, e.g. damping modes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct List {
    /// Scenario key.
    pub key: String,
    /// Values.
    pub values: Vec<String>,
}

/// One range of a Latin hypercube.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Scenario key.
    pub key: String,
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Sampled evenly in log10.
    pub log: bool,
}

/// The whole specification. Points are the product of the grid and list axes in the order
/// given (the first axis varies slowest), times the Latin-hypercube points when there are
/// ranges (`lhs` points, seeded).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SweepSpec {
    /// Scenario file the sweep starts from (the paper's defaults when absent).
    pub scenario: Option<String>,
    /// The base scenario as TOML text (a built-in study's), in place of a file.
    pub scenario_toml: Option<String>,
    /// The study this sweep is, if it is one.
    pub study: Option<String>,
    /// Overrides of the base scenario (`--set`).
    pub set: Vec<String>,
    /// Grid axes.
    pub grids: Vec<Grid>,
    /// List axes.
    pub lists: Vec<List>,
    /// Latin-hypercube points over `ranges` (0: none).
    pub lhs: u32,
    /// Latin-hypercube ranges.
    pub ranges: Vec<Range>,
    /// Seed of the Latin hypercube and of each point's seed.
    pub seed: u64,
}

fn syntax(flag: &'static str, arg: &str, detail: impl Into<String>) -> SpecError {
    SpecError::Syntax {
        flag,
        arg: arg.into(),
        detail: detail.into(),
    }
}

fn number(flag: &'static str, arg: &str, what: &str, text: &str) -> Result<f64, SpecError> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| syntax(flag, arg, format!("{what} `{text}` is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(syntax(flag, arg, format!("{what} must be finite")))
    }
}

fn split_key<'a>(
    flag: &'static str,
    arg: &'a str,
    form: &str,
) -> Result<(&'a str, &'a str), SpecError> {
    let (k, v) = arg
        .split_once('=')
        .ok_or_else(|| syntax(flag, arg, format!("expected {form}")))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(syntax(flag, arg, format!("no key: expected {form}")));
    }
    Ok((k, v))
}

impl SweepSpec {
    /// Add `--grid KEY=START:STOP:COUNT`.
    pub fn add_grid(&mut self, arg: &str) -> Result<(), SpecError> {
        const FORM: &str = "KEY=START:STOP:COUNT";
        let (key, rest) = split_key("--grid", arg, FORM)?;
        let parts: Vec<&str> = rest.split(':').collect();
        let [a, b, c] = parts.as_slice() else {
            return Err(syntax("--grid", arg, format!("expected {FORM}")));
        };
        let start = number("--grid", arg, "START", a)?;
        let stop = number("--grid", arg, "STOP", b)?;
        let count: u32 = c.trim().parse().map_err(|_| {
            syntax(
                "--grid",
                arg,
                format!("COUNT `{c}` is not a whole number >= 1"),
            )
        })?;
        if count < 1 {
            return Err(syntax("--grid", arg, "COUNT must be >= 1"));
        }
        if count > 1_000_000 {
            return Err(syntax("--grid", arg, "COUNT must be <= 1000000"));
        }
        self.remove(key);
        self.grids.push(Grid {
            key: key.into(),
            start,
            stop,
            count,
            log: false,
        });
        Ok(())
    }

    /// Add `--list KEY=V1,V2,...`.
    pub fn add_list(&mut self, arg: &str) -> Result<(), SpecError> {
        let (key, rest) = split_key("--list", arg, "KEY=V1,V2,...")?;
        let values: Vec<String> = rest.split(',').map(|v| v.trim().to_string()).collect();
        if values.iter().any(String::is_empty) {
            return Err(syntax("--list", arg, "empty value: expected KEY=V1,V2,..."));
        }
        self.remove(key);
        self.lists.push(List {
            key: key.into(),
            values,
        });
        Ok(())
    }

    /// Add `--range KEY=LO:HI` (for `--lhs`).
    pub fn add_range(&mut self, arg: &str) -> Result<(), SpecError> {
        const FORM: &str = "KEY=LO:HI";
        let (key, rest) = split_key("--range", arg, FORM)?;
        let (a, b) = rest
            .split_once(':')
            .ok_or_else(|| syntax("--range", arg, format!("expected {FORM}")))?;
        let lo = number("--range", arg, "LO", a)?;
        let hi = number("--range", arg, "HI", b)?;
        if lo > hi {
            return Err(syntax("--range", arg, format!("LO {lo} > HI {hi}")));
        }
        self.remove(key);
        self.ranges.push(Range {
            key: key.into(),
            lo,
            hi,
            log: false,
        });
        Ok(())
    }

    /// Drop every axis over `key`: a later axis over a key replaces an earlier one (so a
    /// study's axes can be narrowed from the command line).
    fn remove(&mut self, key: &str) {
        self.grids.retain(|g| g.key != key);
        self.lists.retain(|l| l.key != key);
        self.ranges.retain(|r| r.key != key);
    }

    /// Mark `--log KEY`: that grid or range is spaced evenly in log10.
    pub fn set_log(&mut self, key: &str) -> Result<(), SpecError> {
        let key = key.trim();
        let mut found = false;
        for g in self.grids.iter_mut().filter(|g| g.key == key) {
            g.log = true;
            found = true;
        }
        for r in self.ranges.iter_mut().filter(|r| r.key == key) {
            r.log = true;
            found = true;
        }
        if found {
            Ok(())
        } else {
            Err(syntax(
                "--log",
                key,
                "names no --grid or --range key of this sweep",
            ))
        }
    }

    /// Check the shape and every value against `base` (each key must be a scenario key of a
    /// type that takes the value; log axes must not cross zero).
    pub fn check(&self, base: &Scenario) -> Result<(), SpecError> {
        if self.grids.is_empty() && self.lists.is_empty() && self.ranges.is_empty() {
            return Err(SpecError::Shape(
                "nothing to sweep: give at least one --grid, --list or --lhs with --range".into(),
            ));
        }
        if self.ranges.is_empty() != (self.lhs == 0) {
            return Err(SpecError::Shape(
                "--lhs N and --range KEY=LO:HI go together (N >= 1, at least one range)".into(),
            ));
        }
        let kinds = ValueKinds::of(base)?;
        let mut seen = std::collections::BTreeSet::new();
        for k in self.keys() {
            kinds.get(&k)?;
            if !seen.insert(k.clone()) {
                return Err(SpecError::Shape(format!("key {k} is swept twice")));
            }
        }
        for g in &self.grids {
            if g.log && (g.start <= 0.0 || g.stop <= 0.0) {
                return Err(syntax(
                    "--log",
                    &g.key,
                    format!(
                        "a log grid needs START and STOP > 0 (got {}:{})",
                        g.start, g.stop
                    ),
                ));
            }
        }
        for r in &self.ranges {
            if r.log && r.lo <= 0.0 {
                return Err(syntax(
                    "--log",
                    &r.key,
                    format!("a log range needs LO > 0 (got {}:{})", r.lo, r.hi),
                ));
            }
        }
        Ok(())
    }

    /// The swept keys in column order: grids, lists, ranges.
    pub fn keys(&self) -> Vec<String> {
        self.grids
            .iter()
            .map(|g| g.key.clone())
            .chain(self.lists.iter().map(|l| l.key.clone()))
            .chain(self.ranges.iter().map(|r| r.key.clone()))
            .collect()
    }

    /// Every point, in order: each a list of (key, value as a TOML literal or word).
    pub fn points(&self, base: &Scenario) -> Result<Vec<Vec<(String, String)>>, SpecError> {
        let kinds = ValueKinds::of(base)?;
        let mut axes: Vec<Vec<(String, String)>> = Vec::new();
        for g in &self.grids {
            let kind = kinds.get(&g.key)?;
            axes.push(
                grid_values(g)
                    .into_iter()
                    .map(|v| (g.key.clone(), kind.format(v)))
                    .collect(),
            );
        }
        for l in &self.lists {
            kinds.get(&l.key)?;
            axes.push(
                l.values
                    .iter()
                    .map(|v| (l.key.clone(), v.clone()))
                    .collect(),
            );
        }
        let mut points: Vec<Vec<(String, String)>> = vec![Vec::new()];
        for axis in &axes {
            let mut next = Vec::with_capacity(points.len() * axis.len());
            for p in &points {
                for v in axis {
                    let mut q = p.clone();
                    q.push(v.clone());
                    next.push(q);
                }
            }
            points = next;
        }
        if !self.ranges.is_empty() {
            let lhs = latin_hypercube(&self.ranges, self.lhs as usize, self.seed);
            let mut kinds_r = Vec::new();
            for r in &self.ranges {
                kinds_r.push(kinds.get(&r.key)?);
            }
            let mut next = Vec::with_capacity(points.len() * lhs.len());
            for p in &points {
                for row in &lhs {
                    let mut q = p.clone();
                    for ((r, kind), v) in self.ranges.iter().zip(&kinds_r).zip(row) {
                        q.push((r.key.clone(), kind.format(*v)));
                    }
                    next.push(q);
                }
            }
            points = next;
        }
        Ok(points)
    }
}

/// The values of a grid axis.
pub fn grid_values(g: &Grid) -> Vec<f64> {
    let n = g.count as usize;
    if n == 1 {
        return vec![g.start];
    }
    (0..n)
        .map(|i| {
            let f = i as f64 / (n - 1) as f64;
            if i == n - 1 {
                g.stop
            } else if g.log {
                10f64.powf(g.start.log10() + f * (g.stop.log10() - g.start.log10()))
            } else {
                g.start + f * (g.stop - g.start)
            }
        })
        .collect()
}

/// `n` points of a Latin hypercube over `ranges` (one stratum per point and range, shuffled),
/// seeded.
fn latin_hypercube(ranges: &[Range], n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cols: Vec<Vec<f64>> = Vec::new();
    for r in ranges {
        let mut strata: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            strata.swap(i, j);
        }
        cols.push(
            strata
                .iter()
                .map(|&s| {
                    let u = (s as f64 + rng.random::<f64>()) / n as f64;
                    if r.log {
                        10f64.powf(r.lo.log10() + u * (r.hi.log10() - r.lo.log10()))
                    } else {
                        r.lo + u * (r.hi - r.lo)
                    }
                })
                .collect(),
        );
    }
    (0..n)
        .map(|i| cols.iter().map(|c| c[i]).collect())
        .collect()
}

/// How a key's value is written in an override: integer keys take whole numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Float,
    Integer,
    Other,
}

impl Kind {
    fn format(self, v: f64) -> String {
        match self {
            Kind::Integer => format!("{}", v.round() as i64),
            _ => format!("{v:?}"),
        }
    }
}

/// The type of every key of a scenario, read from its TOML form.
struct ValueKinds(toml::Table);

impl ValueKinds {
    fn of(base: &Scenario) -> Result<Self, SpecError> {
        let text = base
            .to_toml_string()
            .map_err(|e| SpecError::Scenario(e.to_string()))?;
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| SpecError::Scenario(e.to_string()))?;
        Ok(Self(table))
    }

    fn get(&self, key: &str) -> Result<Kind, SpecError> {
        let unknown = || {
            SpecError::Scenario(format!(
                "{key} names no scenario parameter (keys are section.key, as for --set)"
            ))
        };
        let (section, field) = key.split_once('.').ok_or_else(unknown)?;
        let v = self
            .0
            .get(section)
            .and_then(|s| s.as_table())
            .and_then(|t| t.get(field))
            .ok_or_else(unknown)?;
        Ok(match v {
            toml::Value::Float(_) => Kind::Float,
            toml::Value::Integer(_) => Kind::Integer,
            _ => Kind::Other,
        })
    }
}

/// A point's seed, from the sweep's seed and the point's index (splitmix64), so that it does
/// not depend on the order or the thread that runs it.
pub fn point_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_lists_and_ranges_parse_and_refuse() {
        let mut s = SweepSpec::default();
        s.add_grid("wall.stiffness_n_per_m=100:5000:40").unwrap();
        assert_eq!(s.grids[0].count, 40);
        assert!(s.add_grid("wall.stiffness_n_per_m=100:5000:0").is_err());
        assert!(s.add_grid("wall.stiffness_n_per_m=100:5000").is_err());
        assert!(s.add_grid("=1:2:3").is_err());
        assert!(s.add_range("device.mass_kg=2:1").is_err());
        s.add_list("damping.mode=none,adaptive").unwrap();
        assert!(s.add_list("damping.mode=none,,adaptive").is_err());
        assert!(s.set_log("nothing.here").is_err());
    }

    #[test]
    fn points_are_the_product_first_axis_slowest() {
        let mut s = SweepSpec::default();
        s.add_grid("wall.stiffness_n_per_m=1:3:3").unwrap();
        s.add_list("damping.mode=none,adaptive").unwrap();
        let base = Scenario::default();
        s.check(&base).unwrap();
        let p = s.points(&base).unwrap();
        assert_eq!(p.len(), 6);
        assert_eq!(p[0][0].1, "1.0");
        assert_eq!(p[1][1].1, "adaptive");
        assert_eq!(p[2][0].1, "2.0");
        // integer keys are written as integers
        let mut i = SweepSpec::default();
        i.add_grid("coupling.max_iterations=10:20:2").unwrap();
        assert_eq!(i.points(&base).unwrap()[0][0].1, "10");
    }

    #[test]
    fn log_grids_are_geometric_and_refuse_zero() {
        let g = Grid {
            key: "k".into(),
            start: 1.0,
            stop: 100.0,
            count: 3,
            log: true,
        };
        let v = grid_values(&g);
        assert!((v[1] - 10.0).abs() < 1e-12 && v[2] == 100.0);
        let mut s = SweepSpec::default();
        s.add_grid("wall.damping_n_s_per_m=-1:1:3").unwrap();
        s.set_log("wall.damping_n_s_per_m").unwrap();
        assert!(s.check(&Scenario::default()).is_err());
    }

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        let r = [Range {
            key: "k".into(),
            lo: 0.0,
            hi: 1.0,
            log: false,
        }];
        let pts = latin_hypercube(&r, 10, 3);
        let mut strata: Vec<usize> = pts.iter().map(|p| (p[0] * 10.0) as usize).collect();
        strata.sort_unstable();
        assert_eq!(strata, (0..10).collect::<Vec<_>>());
    }

    #[test]
    fn point_seeds_differ_and_repeat() {
        assert_eq!(point_seed(1, 5), point_seed(1, 5));
        assert_ne!(point_seed(1, 5), point_seed(1, 6));
        assert_ne!(point_seed(1, 5), point_seed(2, 5));
    }
}
