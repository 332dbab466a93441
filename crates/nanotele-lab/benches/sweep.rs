//! Sweep throughput: the 1600-point Z-width map of the sampled wall (2 s runs, B = 0) and 100
//! points of the paper's AFM task (3 s runs), on all the machine's cores. Points per second are
//! the point counts over the medians.

use nanotele_lab::sweep::{self, Prepared, studies};
use std::sync::atomic::AtomicBool;

fn main() {
    divan::main();
}

fn wall_map() -> Prepared {
    let (mut spec, _) = studies::load("zwidth").unwrap();
    spec.lists.clear();
    spec.set.push("wall.damping_n_s_per_m=0.0".into());
    sweep::prepare(spec).unwrap()
}

fn afm_points() -> Prepared {
    let mut spec = sweep::spec::SweepSpec::default();
    spec.add_grid("task.target_depth_m=1.5e-9:3e-9:10").unwrap();
    spec.add_grid("operator.damping_n_s_per_m=3:7:10").unwrap();
    sweep::prepare(spec).unwrap()
}

fn run(p: &Prepared) -> usize {
    let dir = tempfile::tempdir().unwrap();
    let r = sweep::run(p, dir.path(), None, &AtomicBool::new(false), &|_, _| {}).unwrap();
    r.counts.points
}

/// 1600 wall points, 2 s each.
#[divan::bench(sample_count = 5)]
fn wall_map_1600_points(b: divan::Bencher) {
    let p = wall_map();
    assert_eq!(p.points.len(), 1600);
    b.bench(|| run(&p));
}

/// 100 AFM points, the 3 s task each.
#[divan::bench(sample_count = 3)]
fn afm_task_100_points(b: divan::Bencher) {
    let p = afm_points();
    b.bench(|| run(&p));
}
