//! Placement of the Adept cycle (`pmc_kin::placement`): checked on the cycle as the pipeline
//! samples it (1001 samples of the whole cycle, there and back), with the kinematics' own
//! inverse and condition number.

use pmc_kin::{place_cycle, AdeptCycle, Kinematics, PmcParams};

const SAMPLES: usize = 1001;
const BOUND: f64 = 1e4;

/// The worst condition number over the whole cycle, or the number of samples out of reach.
fn worst_condition(kin: &Kinematics, cycle: &AdeptCycle) -> Result<f64, usize> {
    let traj = cycle.sample(SAMPLES).unwrap();
    let mut worst: f64 = 1.0;
    let mut missed = 0;
    for x in traj.x() {
        match kin.configuration(x) {
            Ok(cfg) => worst = worst.max(kin.condition_number(&cfg)),
            Err(_) => missed += 1,
        }
    }
    if missed > 0 {
        Err(missed)
    } else {
        Ok(worst)
    }
}

#[test]
fn the_default_cycle_is_placed_no_worse_than_its_own_centre() {
    let kin = Kinematics::new(&PmcParams::default());
    let cycle = AdeptCycle::at_frequency(3.0);
    let own = worst_condition(&kin, &cycle).expect("the default cycle is reachable");
    let start = std::time::Instant::now();
    let placed = place_cycle(&kin, &cycle, SAMPLES, BOUND).unwrap();
    eprintln!(
        "default robot: own centre {:?}, worst condition {own:.2}; placed at {:?}, {:.2}; \
         {} kinematics evaluations in {:.1} ms",
        cycle.centre(),
        placed.centre,
        placed.worst_condition,
        placed.evaluations,
        start.elapsed().as_secs_f64() * 1e3
    );
    let moved = cycle.centred_at(placed.centre);
    let worst = worst_condition(&kin, &moved).expect("the placed cycle is reachable");
    assert!(worst <= own, "placed {worst} against its own {own}");
    assert!((worst - placed.worst_condition).abs() <= 1e-9 * worst);
    assert!(placed.evaluations < 60_000, "{}", placed.evaluations);
    // The placement moves the shape, not the gripper angle or the moves.
    let (a, b) = (cycle.place(), moved.place());
    assert!((a[3] - b[3]).abs() < 1e-15);
    assert!(((a - cycle.pick()) - (b - moved.pick())).norm() < 1e-12);
}

#[test]
fn a_design_whose_own_placement_is_out_of_reach_gets_a_reachable_one() {
    // Drive axes 0.35 m higher: at z = -0.42 m the collars are 0.77 m below them, beyond
    // r + l = 0.70 m.
    let mut robot = PmcParams::default();
    for limb in &mut robot.limb {
        limb.axis_height = 0.35;
    }
    let kin = Kinematics::new(&robot);
    let cycle = AdeptCycle::at_frequency(3.0);
    let missed = worst_condition(&kin, &cycle).unwrap_err();
    assert_eq!(missed, SAMPLES, "the whole cycle is out of reach");
    let placed = place_cycle(&kin, &cycle, SAMPLES, BOUND).unwrap();
    assert!(!placed.own);
    eprintln!(
        "axes 0.35 m up: placed at {:?}, {:.2}",
        placed.centre, placed.worst_condition
    );
    let worst = worst_condition(&kin, &cycle.centred_at(placed.centre))
        .expect("the placed cycle is reachable");
    assert!(worst <= BOUND && (worst - placed.worst_condition).abs() <= 1e-9 * worst);
    // The same design with the axes at 0 and the cycle 0.35 m lower is the default one: its best
    // placement is the same relative to the axes, to the search's resolution and flatness.
    let base = place_cycle(
        &Kinematics::new(&PmcParams::default()),
        &cycle,
        SAMPLES,
        BOUND,
    )
    .unwrap();
    assert!(
        (placed.worst_condition - base.worst_condition).abs() <= 0.02 * base.worst_condition,
        "{} against {}",
        placed.worst_condition,
        base.worst_condition
    );
}

#[test]
fn a_cycle_no_placement_reaches_is_reported() {
    let kin = Kinematics::new(&PmcParams::default());
    // 3 m across: longer than the whole workspace (2 (r + l) = 1.4 m).
    let cycle = AdeptCycle {
        width: 3.0,
        ..AdeptCycle::at_frequency(3.0)
    };
    let e = place_cycle(&kin, &cycle, SAMPLES, BOUND).unwrap_err();
    let text = e.to_string();
    assert!(e.missed > 0 && e.samples == SAMPLES, "{e:?}");
    assert!(
        text.starts_with("no placement of the cycle within x in [-0.700, 0.700] m")
            && text.contains("r + l = 0.700 m")
            && text.contains(&format!("misses {}", e.missed)),
        "{text}"
    );
    // A bound no condition number meets: nothing is placed either.
    let e = place_cycle(&kin, &AdeptCycle::at_frequency(3.0), SAMPLES, 1.0).unwrap_err();
    assert_eq!(e.missed, SAMPLES);
}
