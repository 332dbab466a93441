//! Min-max normalisation to [-1, 1], as MATLAB's `mapminmax` (the default input and output
//! processing of the networks of paper section 4.2.1).
//!
//! Each column (one network input, or the target) is mapped by
//! `y = (x - centre) * 2 / (max - min)`, `centre = (min + max) / 2`, so `min -> -1` and
//! `max -> +1`; the inverse is `x = centre + y * (max - min) / 2`. A constant column
//! (`min == max`) carries no information: it maps to 0 whatever its value (no division by
//! zero), and its inverse returns the constant. Only `min` and `max` are stored (the rest is
//! derived), so a model file holds exactly what `mapminmax` keeps in its settings.

use serde::{Deserialize, Serialize};

/// Errors from fitting or building a normalisation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NormError {
    /// There was no value to fit a range on.
    #[error(
        "cannot fit a normalisation on an empty column (column {column}); at least one value is needed"
    )]
    Empty {
        /// Index of the column.
        column: usize,
    },
    /// A value was NaN or infinite.
    #[error("value at row {row}, column {column} is {value}; only finite values are allowed")]
    NonFinite {
        /// Row of the offending value.
        row: usize,
        /// Column of the offending value.
        column: usize,
        /// The value itself.
        value: f64,
    },
    /// A range had `min > max` or a non-finite bound.
    #[error("range [{min}, {max}] is invalid; min and max must be finite with min <= max")]
    InvalidRange {
        /// Lower bound given.
        min: f64,
        /// Upper bound given.
        max: f64,
    },
    /// A flat row-major table whose length is not a multiple of its row width.
    #[error(
        "table of {len} values does not split into rows of {width}; the length must be a non-zero multiple of the width"
    )]
    Shape {
        /// Number of values.
        len: usize,
        /// Row width (number of columns).
        width: usize,
    },
}

/// The observed range of one column: what `mapminmax` stores (`xmin`, `xmax`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// Smallest value seen, in the column's physical unit.
    pub min: f64,
    /// Largest value seen, in the column's physical unit.
    pub max: f64,
}

/// Normalisation of one column to [-1, 1] (`mapminmax` with `ymin = -1`, `ymax = 1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinMaxScaler {
    range: Range,
    centre: f64,
    /// `(max - min) / 2`; 0 for a constant column.
    half_range: f64,
    /// `2 / (max - min)`; 0 for a constant column.
    scale: f64,
}

impl MinMaxScaler {
    /// Builds the map for a known range. Fails if a bound is not finite or `min > max`.
    pub fn from_range(min: f64, max: f64) -> Result<Self, NormError> {
        if !(min.is_finite() && max.is_finite() && min <= max) {
            return Err(NormError::InvalidRange { min, max });
        }
        let half_range = 0.5 * (max - min);
        let centre = min + half_range;
        // A range so narrow that 1 / half_range overflows is treated as constant too.
        let scale = if half_range > 0.0 && (1.0 / half_range).is_finite() {
            1.0 / half_range
        } else {
            0.0
        };
        let half_range = if scale == 0.0 { 0.0 } else { half_range };
        Ok(Self {
            range: Range { min, max },
            centre,
            half_range,
            scale,
        })
    }

    /// Fits the range on the values of one column (reported as column 0 in errors).
    pub fn fit(values: &[f64]) -> Result<Self, NormError> {
        Self::fit_column(values.iter().copied(), 0)
    }

    fn fit_column(values: impl Iterator<Item = f64>, column: usize) -> Result<Self, NormError> {
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        let mut any = false;
        for (row, value) in values.enumerate() {
            if !value.is_finite() {
                return Err(NormError::NonFinite { row, column, value });
            }
            min = min.min(value);
            max = max.max(value);
            any = true;
        }
        if !any {
            return Err(NormError::Empty { column });
        }
        Self::from_range(min, max)
    }

    /// The stored range.
    pub fn range(&self) -> Range {
        self.range
    }

    /// True if the column is constant (`min == max`): it then maps to 0.
    pub fn is_constant(&self) -> bool {
        self.scale == 0.0
    }

    /// Physical value to normalised value (`min -> -1`, `max -> 1`; constant column -> 0).
    #[inline(always)]
    pub fn forward(&self, x: f64) -> f64 {
        (x - self.centre) * self.scale
    }

    /// Normalised value back to physical units.
    #[inline(always)]
    pub fn inverse(&self, y: f64) -> f64 {
        self.centre + y * self.half_range
    }

    /// `d forward / d x`: `2 / (max - min)`, or 0 for a constant column.
    #[inline(always)]
    pub fn forward_slope(&self) -> f64 {
        self.scale
    }

    /// `d inverse / d y`: `(max - min) / 2`, or 0 for a constant column.
    #[inline(always)]
    pub fn inverse_slope(&self) -> f64 {
        self.half_range
    }

    /// The centre `(min + max) / 2`, which maps to 0.
    pub fn centre(&self) -> f64 {
        self.centre
    }

    /// The smallest range holding both this one and `other`.
    pub fn union(&self, other: &Self) -> Self {
        let min = self.range.min.min(other.range.min);
        let max = self.range.max.max(other.range.max);
        // Both inputs are valid ranges, so their union is one too.
        Self::from_range(min, max).unwrap_or(*self)
    }
}

/// Per-column normalisation of a table of inputs (one [`MinMaxScaler`] per column).
#[derive(Debug, Clone, PartialEq)]
pub struct Normaliser {
    columns: Vec<MinMaxScaler>,
}

impl Normaliser {
    /// Builds the normaliser from one scaler per column.
    pub fn new(columns: Vec<MinMaxScaler>) -> Self {
        Self { columns }
    }

    /// Builds the normaliser from one range per column.
    pub fn from_ranges(ranges: &[Range]) -> Result<Self, NormError> {
        ranges
            .iter()
            .map(|r| MinMaxScaler::from_range(r.min, r.max))
            .collect::<Result<Vec<_>, _>>()
            .map(Self::new)
    }

    /// Fits the ranges on a flat row-major table of `width` columns (rows concatenated).
    pub fn fit_flat(values: &[f64], width: usize) -> Result<Self, NormError> {
        if width == 0 || values.is_empty() || values.len() % width != 0 {
            return Err(NormError::Shape {
                len: values.len(),
                width,
            });
        }
        (0..width)
            .map(|c| MinMaxScaler::fit_column(values.iter().skip(c).step_by(width).copied(), c))
            .collect::<Result<Vec<_>, _>>()
            .map(Self::new)
    }

    /// Number of columns.
    pub fn len(&self) -> usize {
        self.columns.len()
    }

    /// True if there is no column.
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty()
    }

    /// The per-column scalers.
    pub fn columns(&self) -> &[MinMaxScaler] {
        &self.columns
    }

    /// The per-column ranges.
    pub fn ranges(&self) -> Vec<Range> {
        self.columns.iter().map(MinMaxScaler::range).collect()
    }

    /// Normalises one row into `out` (both of length [`Self::len`]).
    ///
    /// # Panics
    /// If `x` or `out` does not have [`Self::len`] values.
    #[inline]
    pub fn forward_into(&self, x: &[f64], out: &mut [f64]) {
        assert_eq!(x.len(), self.columns.len(), "row width");
        assert_eq!(out.len(), self.columns.len(), "output width");
        for ((o, &xi), c) in out.iter_mut().zip(x).zip(&self.columns) {
            *o = c.forward(xi);
        }
    }

    /// Maps one normalised row back to physical units into `out`.
    ///
    /// # Panics
    /// If `y` or `out` does not have [`Self::len`] values.
    #[inline]
    pub fn inverse_into(&self, y: &[f64], out: &mut [f64]) {
        assert_eq!(y.len(), self.columns.len(), "row width");
        assert_eq!(out.len(), self.columns.len(), "output width");
        for ((o, &yi), c) in out.iter_mut().zip(y).zip(&self.columns) {
            *o = c.inverse(yi);
        }
    }

    /// Column-wise union of the ranges (see [`MinMaxScaler::union`]); `None` if the widths differ.
    pub fn union(&self, other: &Self) -> Option<Self> {
        (self.len() == other.len()).then(|| {
            Self::new(
                self.columns
                    .iter()
                    .zip(&other.columns)
                    .map(|(a, b)| a.union(b))
                    .collect(),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_ends_to_plus_minus_one_and_back() {
        let s = MinMaxScaler::fit(&[2.0, 6.0, 3.0]).expect("finite");
        assert!((s.forward(2.0) + 1.0).abs() < 1e-15);
        assert!((s.forward(6.0) - 1.0).abs() < 1e-15);
        assert!(s.forward(4.0).abs() < 1e-15);
        assert!((s.inverse(s.forward(3.3)) - 3.3).abs() < 1e-15);
    }

    #[test]
    fn constant_column_maps_to_zero() {
        let s = MinMaxScaler::fit(&[5.0, 5.0]).expect("finite");
        assert!(s.is_constant());
        assert_eq!(s.forward(5.0), 0.0);
        assert_eq!(s.forward(7.0), 0.0);
        assert_eq!(s.inverse(0.3), 5.0);
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            MinMaxScaler::fit(&[1.0, f64::NAN]),
            Err(NormError::NonFinite { row: 1, .. })
        ));
        assert!(matches!(
            MinMaxScaler::fit(&[]),
            Err(NormError::Empty { .. })
        ));
        assert!(matches!(
            MinMaxScaler::from_range(2.0, 1.0),
            Err(NormError::InvalidRange { .. })
        ));
        assert!(matches!(
            Normaliser::fit_flat(&[1.0, 2.0, 3.0], 2),
            Err(NormError::Shape { .. })
        ));
    }

    #[test]
    fn flat_table_is_fitted_per_column() {
        let n = Normaliser::fit_flat(&[0.0, 10.0, 1.0, 30.0], 2).expect("valid");
        assert_eq!(n.ranges()[0], Range { min: 0.0, max: 1.0 });
        assert_eq!(
            n.ranges()[1],
            Range {
                min: 10.0,
                max: 30.0
            }
        );
    }
}
