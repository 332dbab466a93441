use nanotele_core::physics::slave::SlaveSide;
use nanotele_core::scenario::Scenario;
fn main() {
    let ft: f64 = std::env::args()
        .nth(1)
        .map(|a| a.parse().unwrap())
        .unwrap_or(250e-9);
    let mut s = Scenario::default();
    s.sampling.rate_hz = 10000.0;
    s.sampling.fine_table_substep_s = ft;
    let t = 1e-4;
    // a faster staircase than the example's (the default run's approach: ~150 nm/s of command)
    let u = |k: usize| 9.5e-9 + 150e-9 * k as f64 * t;
    let mut best = vec![f64::INFINITY; 3000];
    for _ in 0..5 {
        let mut sl = SlaveSide::from_scenario(&s);
        sl.settle(u(0));
        for k in 0..3000 {
            let t0 = std::time::Instant::now();
            sl.advance(u(k)).unwrap();
            best[k] = best[k].min(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    let over = best.iter().filter(|x| **x > 100.0).count();
    let over50 = best.iter().filter(|x| **x > 50.0).count();
    let tot: f64 = best.iter().sum();
    let mx = best.iter().cloned().fold(0.0, f64::max);
    println!(
        "ft {ft:e}: periods > 100 us {over}, > 50 us {over50}, max {mx:.0} us, total {tot:.0} us"
    );
}
