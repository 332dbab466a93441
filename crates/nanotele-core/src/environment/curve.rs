//! A tabulated force-position environment: force on the device along +x [N] against device
//! position [m], linearly interpolated, constant beyond the ends. Memoryless, so Miller's alpha
//! is its local stiffness times T / 2. Reading the table from a CSV file (`[curve]` of the
//! scenario) is `nanotele_lab::environments`; this crate takes the columns.

use super::{Environment, EnvironmentError, EnvironmentRecord};

/// Errors in a curve table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurveError {
    /// Positions do not increase.
    #[error("curve file {path}, row {row}: {detail}")]
    BadRow {
        /// Path.
        path: String,
        /// 1-based data row.
        row: usize,
        /// What is wrong.
        detail: String,
    },
    /// Fewer than two rows.
    #[error("curve file {path}: {rows} data rows, at least 2 needed")]
    TooShort {
        /// Path.
        path: String,
        /// Rows found.
        rows: usize,
    },
}

/// The tabulated curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveEnvironment {
    x: Vec<f64>,
    f: Vec<f64>,
    last_x: f64,
    /// Position where the force first becomes negative (repulsive), used as the "surface"
    /// for the penetration the operator sees.
    surface: f64,
}

impl CurveEnvironment {
    /// Build from points (x strictly increasing, at least two).
    pub fn from_points(x: Vec<f64>, f: Vec<f64>) -> Self {
        let surface = x
            .iter()
            .zip(&f)
            .find(|(_, f)| **f < 0.0)
            .map_or(f64::INFINITY, |(x, _)| *x);
        Self {
            x,
            f,
            last_x: f64::NEG_INFINITY,
            surface,
        }
    }

    /// Build from the columns of table `path` (named in errors): positions `xs` strictly
    /// increasing, at least two rows, forces `fs` beside them.
    pub fn from_table(path: &str, xs: Vec<f64>, fs: Vec<f64>) -> Result<Self, CurveError> {
        let path = path.to_string();
        if let Some(i) = xs.windows(2).position(|w| w[1] <= w[0]) {
            return Err(CurveError::BadRow {
                path,
                row: i + 2,
                detail: format!(
                    "positions must increase strictly ({} after {})",
                    xs[i + 1],
                    xs[i]
                ),
            });
        }
        if xs.len() < 2 {
            return Err(CurveError::TooShort {
                path,
                rows: xs.len(),
            });
        }
        Ok(Self::from_points(xs, fs))
    }

    /// Interpolated force at `x` [N].
    #[inline]
    pub fn force(&self, x: f64) -> f64 {
        let n = self.x.len();
        if x <= self.x[0] {
            return self.f[0];
        }
        if x >= self.x[n - 1] {
            return self.f[n - 1];
        }
        let i = self.x.partition_point(|&xi| xi <= x) - 1;
        let t = (x - self.x[i]) / (self.x[i + 1] - self.x[i]);
        self.f[i] + t * (self.f[i + 1] - self.f[i])
    }
}

impl Environment for CurveEnvironment {
    fn step(&mut self, x: f64, _v: f64) -> Result<f64, EnvironmentError> {
        self.last_x = x;
        Ok(self.force(x))
    }

    fn probe(&self, x: f64, _v: f64) -> f64 {
        self.force(x)
    }

    fn penetration(&self) -> f64 {
        self.last_x - self.surface
    }

    fn record(&self) -> EnvironmentRecord {
        EnvironmentRecord::empty(self.last_x, -self.penetration())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_holds_ends() {
        let c = CurveEnvironment::from_points(vec![0.0, 1.0, 3.0], vec![1.0, -1.0, -5.0]);
        assert_eq!(c.force(-1.0), 1.0);
        assert_eq!(c.force(0.5), 0.0);
        assert_eq!(c.force(2.0), -3.0);
        assert_eq!(c.force(9.0), -5.0);
        assert_eq!(c.surface, 1.0);
    }
}
