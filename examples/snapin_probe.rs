use nanotele::physics::slave::SlaveSide;
use nanotele::scenario::Scenario;
fn main() {
    let mut s = Scenario::default();
    s.sampling.max_substep_s = 2.5e-9;
    s.sampling.far_field_m = f64::INFINITY;
    let mut slave = SlaveSide::from_scenario(&s);
    let t = s.period_s();
    for k in 0..700 {
        let u = 9e-9 + 15e-9 * k as f64 * t;
        let r = slave.advance(u).unwrap();
        if (60..140).contains(&k) || k % 50 == 0 {
            println!(
                "{k} u={:.3}nm xs={:.4}nm xi={:.4}nm h={:.4}nm F={:.2}nN min={:.2} max={:.2} changes={}",
                u * 1e9,
                slave.state[0] * 1e9,
                slave.state[2] * 1e9,
                slave.separation() * 1e9,
                r.tip_force * 1e9,
                r.min_tip_force * 1e9,
                r.max_tip_force * 1e9,
                r.contact_changes
            );
        }
    }
}
