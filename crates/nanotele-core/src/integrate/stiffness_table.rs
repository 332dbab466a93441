//! A lazily filled table of discretisations of the linear part with a reference stiffness
//! folded in: for a force input `F` (column 1 of `B`, `b_F`) that depends on the state through
//! `c^T z` with local slope `dF/d(-c^T z) = g`, the entry for the tabulated `g_i` nearest `g`
//! discretises
//!
//! ```text
//! A_g = A - g_i b_F c^T
//! ```
//!
//! so that only the residual `F - g_i (const - c^T z)` is left to the explicit (ETD2) force
//! input. The slave side uses it with `c = (1, 0, 1, 0)` (the separation
//! `h = g0 - x_s - xi`) and the tip-sample stiffness `g = dF_e/dh`. Entries `g_i = k * spacing`
//! cover `|g_i| <= TABLE_RANGE_N_PER_M`. A table may also have a finer core
//! ([`StiffnessTable::new_with_fine_core`]): entries every `fine_spacing` for `|g| <= fine_range`,
//! for the whole-sample steps of the far field, where a van der Waals gradient of a few
//! hundredths of a N/m shifts the stage's ringing measurably over the many samples it lasts.
//!
//! # Sharing
//!
//! The entries live in a store shared by every table with the same parameters (the exact bits
//! of `A`, `B`, `c`, `h`, the spacing and the fine core) in the process: clones of a table,
//! the copies an identification makes, and the later runs of a sweep or a benchmark with the
//! same slave side find the entries the first one built (an entry depends on those parameters
//! and its index only, so it has the same bits whoever builds it). A process-wide cache keeps
//! the stores of the [`TABLE_CACHE_CAPACITY`] tables most recently made beyond those still in
//! use; older ones are dropped when their last table goes. So a sweep over thousands of slave
//! sides holds at most that many stores besides its live tables, each at most one entry per
//! index ([`StiffnessTable::memory_bytes`]). [`clear_table_cache`] empties the cache (a cold
//! start, as in the first run of a process).

use std::any::Any;
use std::sync::{Arc, Mutex, OnceLock};

use nalgebra::{SMatrix, SVector};

use super::Discretisation;

/// Stores of tables the process-wide cache keeps beyond those in use: 32, the five tables of a
/// slave side with the default integrator for six slave sides (a sweep alternating a few
/// parameter sets keeps its entries).
pub const TABLE_CACHE_CAPACITY: usize = 32;

/// The entries of every table with the same parameters.
#[derive(Debug)]
struct Store<const N: usize> {
    entries: Vec<OnceLock<Box<Discretisation<N, 2>>>>,
}

/// A store's key: N and the bits of the table's parameters.
type Key = Vec<u64>;

/// The process-wide cache: (key, store) from the least to the most recently made table.
type Cache = Vec<(Key, Arc<dyn Any + Send + Sync>)>;

fn cache() -> &'static Mutex<Cache> {
    static CACHE: OnceLock<Mutex<Cache>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(Vec::new()))
}

/// Empty the process-wide cache of table entries: tables made after this build their entries
/// anew (tables in use keep theirs). For cold-start measurements.
pub fn clear_table_cache() {
    cache().lock().unwrap_or_else(|e| e.into_inner()).clear();
}

/// Stores held by the process-wide cache (at most [`TABLE_CACHE_CAPACITY`]).
pub fn table_cache_len() -> usize {
    cache().lock().unwrap_or_else(|e| e.into_inner()).len()
}

/// The store for `key` with `slots` entries: the cached one, or a new empty one (cached, the
/// least recent dropped beyond the capacity).
fn store<const N: usize>(key: Key, slots: usize) -> Arc<Store<N>> {
    let mut c = cache().lock().unwrap_or_else(|e| e.into_inner());
    if let Some(pos) = c.iter().position(|(k, _)| *k == key) {
        let (k, any) = c.remove(pos);
        if let Ok(st) = Arc::clone(&any).downcast::<Store<N>>() {
            if st.entries.len() == slots {
                c.push((k, any));
                return st;
            }
        }
    }
    let st = Arc::new(Store {
        entries: (0..slots).map(|_| OnceLock::new()).collect(),
    });
    c.push((key, st.clone() as Arc<dyn Any + Send + Sync>));
    if c.len() > TABLE_CACHE_CAPACITY {
        c.remove(0);
    }
    st
}

/// Stiffness range covered by the table [N/m]; beyond it, [`StiffnessTable::index`] is `None`.
pub const TABLE_RANGE_N_PER_M: f64 = 4000.0;

/// Lazily filled table of discretisations, one per reference stiffness `g_i` (the entries
/// shared, see the module doc).
#[derive(Debug, Clone)]
pub struct StiffnessTable<const N: usize> {
    a: SMatrix<f64, N, N>,
    b: SMatrix<f64, N, 2>,
    c: SVector<f64, N>,
    h: f64,
    spacing: f64,
    /// Index offset: entry k holds g = (k - offset) * spacing.
    offset: i64,
    /// Finer core: (spacing, range, index offset); its entries follow the coarse ones.
    fine: Option<(f64, f64, i64)>,
    entries: Arc<Store<N>>,
}

impl<const N: usize> StiffnessTable<N> {
    /// A table for `z' = A z + B (u, F)` over steps `h` [s], the force coupled to the state
    /// through `c` (see the module doc), stiffnesses every `spacing` [N/m].
    pub fn new(
        a: SMatrix<f64, N, N>,
        b: SMatrix<f64, N, 2>,
        c: SVector<f64, N>,
        h: f64,
        spacing: f64,
    ) -> Self {
        Self::make(a, b, c, h, spacing, None)
    }

    /// [`StiffnessTable::new`] with a finer core: stiffnesses with `|g| <= fine_range` [N/m]
    /// map to entries every `fine_spacing` [N/m] (`fine_spacing < spacing`).
    pub fn new_with_fine_core(
        a: SMatrix<f64, N, N>,
        b: SMatrix<f64, N, 2>,
        c: SVector<f64, N>,
        h: f64,
        (spacing, fine_spacing, fine_range): (f64, f64, f64),
    ) -> Self {
        let n = (fine_range / fine_spacing).ceil() as i64;
        Self::make(a, b, c, h, spacing, Some((fine_spacing, fine_range, n)))
    }

    fn make(
        a: SMatrix<f64, N, N>,
        b: SMatrix<f64, N, 2>,
        c: SVector<f64, N>,
        h: f64,
        spacing: f64,
        fine: Option<(f64, f64, i64)>,
    ) -> Self {
        let offset = (TABLE_RANGE_N_PER_M / spacing).ceil() as i64;
        let mut t = Self {
            a,
            b,
            c,
            h,
            spacing,
            offset,
            fine,
            entries: Arc::new(Store {
                entries: Vec::new(),
            }),
        };
        t.share();
        t
    }

    /// Attach the shared store of this table's parameters.
    fn share(&mut self) {
        let slots = self.slots();
        let mut key: Key = vec![N as u64, self.h.to_bits(), self.spacing.to_bits()];
        key.extend(
            self.a
                .iter()
                .chain(&self.b)
                .chain(&self.c)
                .map(|x| x.to_bits()),
        );
        if let Some((fs, fr, n)) = self.fine {
            key.extend([fs.to_bits(), fr.to_bits(), n as u64]);
        }
        self.entries = store::<N>(key, slots);
    }

    /// Number of entries (coarse, then the fine core).
    fn slots(&self) -> usize {
        let fine = self.fine.map_or(0, |(_, _, n)| 2 * n + 1);
        (2 * self.offset + 1 + fine) as usize
    }

    /// Entries built so far (by this table or any sharing its store).
    pub fn built(&self) -> usize {
        self.entries
            .entries
            .iter()
            .filter(|e| e.get().is_some())
            .count()
    }

    /// Bytes the store holds: a slot per entry, a discretisation per built one.
    pub fn memory_bytes(&self) -> usize {
        self.slots() * std::mem::size_of::<OnceLock<Box<Discretisation<N, 2>>>>()
            + self.built() * std::mem::size_of::<Discretisation<N, 2>>()
    }

    /// Whether `other` shares this table's entries.
    pub fn shares_entries_with(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.entries, &other.entries)
    }

    /// Build every entry whose stiffness lies in `[g_lo, g_hi]` [N/m] (clamped to the table),
    /// so that no later [`StiffnessTable::get`] in that range builds one. Returns the entries
    /// built now.
    pub fn prefill(&self, g_lo: f64, g_hi: f64) -> usize {
        let mut built = 0;
        let mut fill = |i: usize, g: f64| {
            if self.entries.entries[i].get().is_none() {
                self.get(i, g);
                built += 1;
            }
        };
        let k = |g: f64, spacing: f64, n: i64| (g / spacing).round().clamp(-(n as f64), n as f64);
        if g_lo.is_nan() || g_hi.is_nan() || g_lo > g_hi {
            return 0;
        }
        let (k0, k1) = (
            k(g_lo, self.spacing, self.offset),
            k(g_hi, self.spacing, self.offset),
        );
        // coarse entries whose stiffnesses all lie inside the fine core are never looked up
        let core = self.fine.map_or(-1.0, |(_, range, _)| range);
        for j in (k0 as i64)..=(k1 as i64) {
            let g = j as f64 * self.spacing;
            if g.abs() + 0.5 * self.spacing > core {
                fill((j + self.offset) as usize, g);
            }
        }
        if let Some((spacing, range, n)) = self.fine {
            if g_lo <= range && g_hi >= -range {
                let base = 2 * self.offset + 1 + n;
                let (k0, k1) = (k(g_lo, spacing, n), k(g_hi, spacing, n));
                for j in (k0 as i64)..=(k1 as i64) {
                    fill((j + base) as usize, j as f64 * spacing);
                }
            }
        }
        built
    }

    /// Index and stiffness of the entry nearest `g`, if inside the table.
    #[inline]
    pub fn index(&self, g: f64) -> Option<(usize, f64)> {
        if let Some((spacing, range, n)) = self.fine {
            if g.abs() <= range {
                let k = (g / spacing).round().clamp(-(n as f64), n as f64);
                let base = 2 * self.offset + 1 + n;
                return Some(((k as i64 + base) as usize, k * spacing));
            }
        }
        let k = (g / self.spacing).round();
        if k.is_nan() || k.abs() > self.offset as f64 {
            return None;
        }
        Some(((k as i64 + self.offset) as usize, k * self.spacing))
    }

    /// The discretisation for entry `i` with stiffness `g` (as returned by
    /// [`StiffnessTable::index`]): the linear part `A_g = A - g b_F c^T`, built on first use.
    #[inline]
    pub fn get(&self, i: usize, g: f64) -> &Discretisation<N, 2> {
        self.entries.entries[i].get_or_init(|| {
            let (b, c) = (&self.b, &self.c);
            let mut ag = self.a;
            // Only the coupled columns change (an exact zero would flip the sign of a -0).
            for j in (0..N).filter(|&j| c[j] != 0.0) {
                for r in 0..N {
                    ag[(r, j)] -= g * c[j] * b[(r, 1)];
                }
            }
            Box::new(Discretisation::new(&ag, b, self.h))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    fn table() -> StiffnessTable<2> {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        StiffnessTable::new(a, b, Vector2::new(1.0, 0.0), 0.01, 0.5)
    }

    #[test]
    fn index_rounds_to_the_nearest_entry_inside_the_range() {
        let t = table();
        let (i0, g0) = t.index(0.0).expect("inside");
        assert_eq!(g0, 0.0);
        let (i, g) = t.index(1.3).expect("inside");
        assert_eq!((i - i0, g), (3, 1.5));
        let (i, g) = t.index(-0.7).expect("inside");
        assert_eq!((i0 - i, g), (1, -0.5));
        assert!(t.index(TABLE_RANGE_N_PER_M + 1.0).is_none());
        assert!(t.index(f64::NAN).is_none());
    }

    #[test]
    fn fine_core_has_its_own_entries_and_spacing() {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        let t = StiffnessTable::new_with_fine_core(
            a,
            b,
            Vector2::new(1.0, 0.0),
            0.01,
            (0.5, 0.01, 0.2),
        );
        let (i, g) = t.index(0.123).expect("inside");
        assert!((g - 0.12).abs() < 1e-12, "{g}");
        let (j, g2) = t.index(-0.2).expect("inside");
        assert!((g2 + 0.2).abs() < 1e-12);
        assert_ne!(i, j);
        // beyond the core: the coarse spacing
        assert_eq!(t.index(0.3).map(|e| e.1), Some(0.5));
        let a = Matrix2::new(0.0, 1.0, -4.0 - g * -0.5, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        assert_eq!(*t.get(i, g), Discretisation::new(&a, &b, 0.01));
    }

    #[test]
    fn entry_discretises_the_stiffened_matrix() {
        let t = table();
        let (i, g) = t.index(2.0).expect("inside");
        let d = *t.get(i, g);
        let a = Matrix2::new(0.0, 1.0, -4.0 - 2.0 * -0.5, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        assert_eq!(d, Discretisation::new(&a, &b, 0.01));
        // built once, then reused
        assert_eq!(*t.get(i, g), d);
    }

    /// A table of unique parameters (its own store, whatever the other tests make).
    fn unique(h: f64) -> StiffnessTable<2> {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        StiffnessTable::new(a, b, Vector2::new(1.0, 0.0), h, 0.5)
    }

    /// A second table with the same parameters shares the first one's entries, which have the
    /// bits of a fresh discretisation (the reference dynamic path); a clone shares them too.
    #[test]
    fn tables_with_the_same_parameters_share_bitwise_equal_entries() {
        let t = unique(0.0123456789);
        let (i, g) = t.index(2.0).expect("inside");
        let d = *t.get(i, g);
        let u = unique(0.0123456789);
        assert!(u.shares_entries_with(&t) && t.clone().shares_entries_with(&t));
        assert_eq!(u.built(), 1);
        let a = Matrix2::new(0.0, 1.0, -4.0 - 2.0 * -0.5, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        let fresh = Discretisation::new_dynamic(&a, &b, 0.0123456789);
        let bits = |d: &Discretisation<2, 2>| d.bits();
        assert_eq!(bits(u.get(i, g)), bits(&fresh));
        assert_eq!(bits(&d), bits(&fresh));
        // another step: another store
        assert!(!unique(0.0123456788).shares_entries_with(&t));
    }

    /// The cache holds at most its capacity of stores: a table made long ago (and let go)
    /// is forgotten, one still in use keeps its entries.
    #[test]
    fn the_cache_is_bounded_and_tables_in_use_keep_their_entries() {
        let first = unique(0.0234567);
        let (i, g) = first.index(1.0).expect("inside");
        first.get(i, g);
        let gone = unique(0.0234568);
        gone.get(i, g);
        drop(gone);
        for k in 0..2 * TABLE_CACHE_CAPACITY {
            let t = unique(0.03 + 1e-6 * k as f64);
            t.get(i, g);
            assert!(table_cache_len() <= TABLE_CACHE_CAPACITY);
        }
        assert_eq!(first.built(), 1, "a table in use keeps its entries");
        let again = unique(0.0234568);
        assert_eq!(again.built(), 0, "a forgotten store is not found again");
        assert!(again.memory_bytes() >= again.slots() * 8);
        eprintln!(
            "slot {} bytes, entry {} bytes",
            std::mem::size_of::<OnceLock<Box<Discretisation<4, 2>>>>(),
            std::mem::size_of::<Discretisation<4, 2>>()
        );
    }

    /// Prefill builds every entry of a range, then nothing more; lookups in the range build
    /// none; the fine core and the coarse entries beyond it are both filled.
    #[test]
    fn prefill_builds_the_range_once() {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = SMatrix::<f64, 2, 2>::new(0.0, 0.0, 1.0, -0.5);
        let t = StiffnessTable::new_with_fine_core(
            a,
            b,
            Vector2::new(1.0, 0.0),
            0.0345678,
            (0.5, 0.01, 0.2),
        );
        // fine core -0.1..0.2 (31 entries); coarse entries 0.0 (for 0.2 < |g| <= 0.25), 0.5
        // and 1.0
        let n = t.prefill(-0.1, 1.2);
        assert_eq!(n, 31 + 3);
        assert_eq!(t.prefill(-0.1, 1.2), 0);
        for g in [-0.1, 0.0, 0.123, 0.2, 0.21, 0.74, 1.2] {
            let (i, gi) = t.index(g).expect("inside");
            t.get(i, gi);
        }
        assert_eq!(t.built(), n, "no entry built after the prefill");
        assert_eq!(t.prefill(f64::NAN, 1.0), 0);
    }
}
